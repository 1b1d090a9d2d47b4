// Scan Context: query time against the database size, and the loops of a run against its
// ground truth. Usage:
//   bench_scancontext --query [--entries N] [--queries Q] [--json FILE]
//       a database of N places (default 10,000) made from the real KITTI drive 0013's scans
//       (keyframe clouds: 0.3 m voxels, each scan under 70 random yaws), then Q queries (default
//       1,000): descriptor, k-d tree search and column shift, timed each; reports the median,
//       p99 and max, and the search alone;
//   bench_scancontext --eval DIR [--png FILE] [--json FILE]
//       the loops of a `gcslam run` folder with the scancontext module (scancontext_queries.csv,
//       loop_attempts.csv, scancontext_timing.csv) against its gt.tum: revisits (a keyframe with an older one, outside
//       the exclusion window, within 5 m in truth), precision and recall of the accepted loops
//       (a loop is wrong when its T_from_to is more than 1 m or 2 deg from the truth), the
//       verification time, and the descriptor's precision/recall curve over the threshold
//       (its best candidate right when within 5 m in truth) as a PNG through gnuplot.
#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <random>
#include <sstream>
#include <string>

#include "data_dir.hpp"
#include "gcslam/common/fs.hpp"
#include "gcslam/common/so3.hpp"
#include "gcslam/common/trajectory.hpp"
#include "gcslam/io/kitti.hpp"
#include "gcslam/scancontext/database.hpp"
#include "gcslam/scancontext/detector.hpp"

using namespace gcslam;
using namespace gcslam::scancontext;
namespace fs = std::filesystem;

namespace {

constexpr double kRevisitM = 5.0;         ///< [m] a revisit: an older keyframe this close in truth
constexpr double kWrongM = 1.0;           ///< [m] a loop this far from the truth is wrong
constexpr double kWrongRad = 2 * M_PI / 180;

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const size_t i = std::min(v.size() - 1, static_cast<size_t>(std::round(p / 100 * (v.size() - 1))));
  return v[i];
}

int query(int entries, int queries, const std::string& json) {
  const fs::path drive = testdata::kittiDrive0013();
  if (!fs::exists(drive)) {
    std::fprintf(stderr, "bench_scancontext: KITTI drive not found at %s (set GCSLAM_DATA_DIR)\n", drive.c_str());
    return 1;
  }
  const io::KittiDrive d(drive);
  std::vector<std::vector<Eigen::Vector3f>> clouds;
  for (size_t i = 0; i < d.numScans(); ++i) {
    const LidarScan s = d.readScan(i);
    std::vector<Eigen::Vector3f> c;
    const Eigen::Isometry3f T = s.T_body_lidar.cast<float>();
    for (const auto& p : s.points) c.push_back(T * Eigen::Vector3f(p.x, p.y, p.z));
    clouds.push_back(voxelDownsample(c, 0.3));
  }
  Params p;
  Database db(p.descriptor, p.search);
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> yaw(-M_PI, M_PI);
  auto levelled = [&](double y) { return Eigen::AngleAxisd(y, Eigen::Vector3d::UnitZ()).toRotationMatrix(); };
  const auto t_build = std::chrono::steady_clock::now();
  for (int i = 0; i < entries; ++i) {
    Entry e;
    e.id = i;
    e.utime = static_cast<int64_t>(i) * 100'000;
    e.descriptor = makeDescriptor(clouds[static_cast<size_t>(i) % clouds.size()], levelled(yaw(rng)), p.descriptor);
    db.add(std::move(e));
  }
  const double build_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_build).count();
  // Queries after the whole database: every entry is searchable (the tree is built at the first).
  const int64_t t_query = static_cast<int64_t>(entries) * 100'000 + 60'000'000;
  db.search(makeDescriptor(clouds[0], levelled(0), p.descriptor), t_query);
  std::vector<double> total_ms, search_ms;
  for (int q = 0; q < queries; ++q) {
    const auto& c = clouds[static_cast<size_t>(q) % clouds.size()];
    const auto t0 = std::chrono::steady_clock::now();
    const Descriptor desc = makeDescriptor(c, levelled(yaw(rng)), p.descriptor);
    const auto t1 = std::chrono::steady_clock::now();
    const auto found = db.search(desc, t_query);
    const auto t2 = std::chrono::steady_clock::now();
    if (found.empty()) return 1;
    total_ms.push_back(std::chrono::duration<double, std::milli>(t2 - t0).count());
    search_ms.push_back(std::chrono::duration<double, std::milli>(t2 - t1).count());
  }
  const double points = [&] {
    double n = 0;
    for (const auto& c : clouds) n += static_cast<double>(c.size());
    return n / static_cast<double>(clouds.size());
  }();
  std::printf("database %d places (%zu in the k-d tree), keyframe clouds of %.0f points on average, built in %.2f s\n",
              entries, db.treeSize(), points, build_s);
  std::printf("query (descriptor + search + column shift of %d candidates), %d queries: median %.3f ms, p99 %.3f ms, max %.3f ms\n",
              p.search.candidates, queries, percentile(total_ms, 50), percentile(total_ms, 99),
              percentile(total_ms, 100));
  std::printf("search + column shift alone: median %.3f ms, p99 %.3f ms\n", percentile(search_ms, 50),
              percentile(search_ms, 99));
  if (!json.empty()) {
    nlohmann::ordered_json j = {{"entries", entries},          {"queries", queries},
                                {"median_ms", percentile(total_ms, 50)}, {"p99_ms", percentile(total_ms, 99)},
                                {"max_ms", percentile(total_ms, 100)},   {"search_median_ms", percentile(search_ms, 50)}};
    writeFileAtomic(json, j.dump(2) + "\n");
  }
  return 0;
}

std::vector<std::vector<std::string>> readCsv(const fs::path& path) {
  std::ifstream f(path);
  if (!f) throw std::runtime_error(path.string() + ": cannot open");
  std::vector<std::vector<std::string>> rows;
  std::string line;
  std::getline(f, line);  // header
  while (std::getline(f, line)) {
    std::vector<std::string> cells;
    std::string cell;
    bool quoted = false;
    for (char ch : line) {
      if (ch == '"') quoted = !quoted;
      else if (ch == ',' && !quoted) cells.push_back(cell), cell.clear();
      else cell += ch;
    }
    cells.push_back(cell);
    rows.push_back(cells);
  }
  return rows;
}

/// A run's keyframes: id, time, truth and best descriptor candidate.
struct Run {
  struct Query {
    int64_t id, utime, best;
    double distance;
  };
  std::vector<Query> queries;
  std::map<int64_t, Eigen::Isometry3d> truth;  ///< keyframe id -> T_world_body
};

Run readRun(const fs::path& dir) {
  std::map<int64_t, Eigen::Isometry3d> gt_at;
  for (const auto& p : readTum(dir / "gt.tum")) gt_at[p.utime] = p.T;
  Run run;
  for (const auto& r : readCsv(dir / "scancontext_queries.csv")) {
    Run::Query q{std::stoll(r[0]), std::stoll(r[1]), std::stoll(r[2]), r[3] == "nan" ? NAN : std::stod(r[3])};
    const auto it = gt_at.find(q.utime);
    if (it == gt_at.end()) throw std::runtime_error("keyframe " + r[0] + ": no ground truth at its time " + r[1]);
    run.truth[q.id] = it->second;
    run.queries.push_back(q);
  }
  return run;
}

/// Keyframes with an older one, outside the exclusion window, within kRevisitM in truth.
std::map<int64_t, bool> revisitsOf(const Run& run, double window_us) {
  std::map<int64_t, bool> revisit;
  for (const auto& q : run.queries) {
    bool r = false;
    for (const auto& o : run.queries) {
      if (static_cast<double>(q.utime - o.utime) < window_us) break;
      if ((run.truth.at(o.id).translation() - run.truth.at(q.id).translation()).norm() <= kRevisitM) {
        r = true;
        break;
      }
    }
    revisit[q.id] = r;
  }
  return revisit;
}

struct LoopScore {
  int attempts = 0, accepted = 0, wrong = 0;
  std::map<int64_t, bool> closed;  ///< keyframes with a right loop
  std::vector<double> err_m, err_deg, ms;
};

/// Every verification of loop_attempts.csv, the accepted ones against the truth.
LoopScore scoreLoops(const fs::path& dir, const Run& run) {
  LoopScore s;
  for (const auto& r : readCsv(dir / "scancontext_timing.csv"))
    if (r[1] == "verify") s.ms.push_back(std::stod(r[3]));
  for (const auto& r : readCsv(dir / "loop_attempts.csv")) {
    ++s.attempts;
    if (r[6] != "1") continue;
    ++s.accepted;
    const int64_t to = std::stoll(r[0]), from = std::stoll(r[1]);
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.translation() = Eigen::Vector3d(std::stod(r[11]), std::stod(r[12]), std::stod(r[13]));
    T.linear() = Eigen::Quaterniond(std::stod(r[14]), std::stod(r[15]), std::stod(r[16]), std::stod(r[17]))
                     .normalized().toRotationMatrix();
    const Eigen::Isometry3d E = (run.truth.at(from).inverse() * run.truth.at(to)).inverse() * T;
    const double em = E.translation().norm(), ed = rotationAngle(E.linear()) * 180 / M_PI;
    s.err_m.push_back(em);
    s.err_deg.push_back(ed);
    if (em > kWrongM || ed > kWrongRad * 180 / M_PI) {
      ++s.wrong;
      std::printf("WRONG loop %lld -> %lld: %.2f m, %.2f deg from the truth\n", static_cast<long long>(from),
                  static_cast<long long>(to), em, ed);
    } else {
      s.closed[to] = true;
    }
  }
  return s;
}

/// The descriptor alone over the threshold: printed, and as JSON; the gnuplot data in `data`.
nlohmann::ordered_json descriptorCurve(const Run& run, int revisits, std::string* data) {
  std::ostringstream curve;
  curve << "# threshold precision_pct recall_pct\n";
  nlohmann::ordered_json j = nlohmann::ordered_json::array();
  for (int k = 1; k <= 16; ++k) {
    const double th = 0.05 * k;
    int tp = 0, fp = 0;
    for (const auto& q : run.queries) {
      if (!(q.distance < th) || q.best < 0) continue;
      const bool right = (run.truth.at(q.best).translation() - run.truth.at(q.id).translation()).norm() <= kRevisitM;
      (right ? tp : fp)++;
    }
    const double pr = tp + fp ? 100.0 * tp / (tp + fp) : 100.0, rc = revisits ? 100.0 * tp / revisits : NAN;
    curve << th << " " << pr << " " << rc << "\n";
    j.push_back({{"threshold", th}, {"precision_pct", pr}, {"recall_pct", rc}});
    std::printf("descriptor below %.2f: precision %.1f %% recall %.1f %% (%d right, %d wrong)\n", th, pr, rc, tp, fp);
  }
  *data = curve.str();
  return j;
}

bool plotCurve(const std::string& data, const fs::path& dir, const std::string& png) {
  const fs::path dat = fs::path(png).replace_extension(".dat"), script = fs::path(png).replace_extension(".gp");
  writeFileAtomic(dat, data);
  std::ostringstream gp;
  gp << "set terminal pngcairo size 800,600\nset output '" << png << "'\n"
     << "set title 'Scan Context descriptor: precision and recall over the threshold (" << dir.filename().string()
     << ")' noenhanced\nset xlabel 'recall [%]'\nset ylabel 'precision [%]'\nset xrange [0:100]\nset yrange [0:105]\n"
     << "set grid\nplot '" << dat.string() << "' using 3:2 with linespoints title 'threshold 0.05 to 0.80', "
     << "'' using 3:2:(sprintf('%.2f', $1)) with labels offset 1,1 notitle\n";
  writeFileAtomic(script, gp.str());
  if (std::system(("gnuplot '" + script.string() + "'").c_str()) != 0) {
    std::fprintf(stderr, "bench_scancontext: gnuplot failed on %s\n", script.c_str());
    return false;
  }
  std::printf("curve: %s\n", png.c_str());
  return true;
}

int eval(const fs::path& dir, const std::string& png, const std::string& json) {
  const Run run = readRun(dir);
  const Params defaults;
  const auto revisit = revisitsOf(run, defaults.search.exclude_recent_s * 1e6);
  int revisits = 0, recalled = 0;
  const LoopScore s = scoreLoops(dir, run);
  for (const auto& [id, r] : revisit) {
    revisits += r ? 1 : 0;
    recalled += (r && s.closed.count(id)) ? 1 : 0;
  }
  const double precision = s.accepted ? 100.0 * (s.accepted - s.wrong) / s.accepted : NAN;
  const double recall = revisits ? 100.0 * recalled / revisits : NAN;
  const double worst_m = s.err_m.empty() ? 0 : percentile(s.err_m, 100);
  const double worst_deg = s.err_deg.empty() ? 0 : percentile(s.err_deg, 100);
  std::printf("%s: %zu keyframes, %d revisits within %.0f m outside the %.0f s window\n", dir.c_str(),
              run.queries.size(), revisits, kRevisitM, defaults.search.exclude_recent_s);
  std::printf("loops: %d verified of %d attempts, %d wrong: precision %.1f %%, recall %.1f %% (%d of %d revisits)\n",
              s.accepted, s.attempts, s.wrong, precision, recall, recalled, revisits);
  std::printf("loop error against the truth: median %.3f m %.3f deg, worst %.3f m %.3f deg\n", percentile(s.err_m, 50),
              percentile(s.err_deg, 50), worst_m, worst_deg);
  std::printf("verification: median %.1f ms, p90 %.1f ms, max %.1f ms\n", percentile(s.ms, 50), percentile(s.ms, 90),
              percentile(s.ms, 100));
  std::string data;
  const nlohmann::ordered_json jcurve = descriptorCurve(run, revisits, &data);
  if (!png.empty() && !plotCurve(data, dir, png)) return 1;
  if (!json.empty()) {
    nlohmann::ordered_json j = {{"keyframes", run.queries.size()}, {"revisits", revisits},     {"attempts", s.attempts},
                                {"accepted", s.accepted},          {"wrong", s.wrong},         {"precision_pct", precision},
                                {"recall_pct", recall},            {"worst_error_m", worst_m}, {"worst_error_deg", worst_deg},
                                {"verify_median_ms", percentile(s.ms, 50)}, {"descriptor_curve", jcurve}};
    writeFileAtomic(json, j.dump(2) + "\n");
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  std::string mode, dir, png, json;
  int entries = 10000, queries = 1000;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) throw std::invalid_argument(a + " needs a value");
      return argv[++i];
    };
    if (a == "--query") mode = "query";
    else if (a == "--eval") mode = "eval", dir = next();
    else if (a == "--entries") entries = std::stoi(next());
    else if (a == "--queries") queries = std::stoi(next());
    else if (a == "--png") png = next();
    else if (a == "--json") json = next();
    else {
      std::fprintf(stderr, "usage: bench_scancontext --query [--entries N] [--queries Q] [--json F] | --eval DIR [--png F] [--json F]\n");
      return 2;
    }
  }
  try {
    if (mode == "query") return query(entries, queries, json);
    if (mode == "eval") return eval(dir, png, json);
    std::fprintf(stderr, "bench_scancontext: give --query or --eval DIR\n");
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_scancontext: %s\n", e.what());
    return 1;
  }
}
