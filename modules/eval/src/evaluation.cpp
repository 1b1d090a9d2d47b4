#include "gcslam/eval/evaluation.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "gcslam/common/trajectory.hpp"

namespace gcslam::eval {
namespace fs = std::filesystem;

TrajectoryFormat detectFormat(const fs::path& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot open trajectory file " + path.string());
  std::string line;
  while (std::getline(in, line)) {
    const auto first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos || line[first] == '#') continue;
    std::istringstream ss(line);
    int n = 0;
    for (double d; ss >> d;) ++n;
    if (n == 8) return TrajectoryFormat::Tum;
    if (n == 12 || n == 13) return TrajectoryFormat::Kitti;
    throw std::runtime_error(path.string() + ": first data line has " + std::to_string(n) +
                             " numbers; expected 8 (TUM: t x y z qx qy qz qw), 12 (KITTI 3x4) "
                             "or 13 (frame index and KITTI 3x4)");
  }
  throw std::runtime_error(path.string() + ": no poses");
}

std::vector<StampedPose> readTrajectory(const fs::path& path, TrajectoryFormat* fmt) {
  const TrajectoryFormat f = detectFormat(path);
  if (fmt) *fmt = f;
  return f == TrajectoryFormat::Tum ? readTum(path) : readKitti(path);
}

Eigen::Matrix3d upAxisRotation(const std::string& axis) {
  Eigen::Vector3d u;
  if (axis == "z") u = Eigen::Vector3d::UnitZ();
  else if (axis == "-z") u = -Eigen::Vector3d::UnitZ();
  else if (axis == "y") u = Eigen::Vector3d::UnitY();
  else if (axis == "-y") u = -Eigen::Vector3d::UnitY();
  else if (axis == "x") u = Eigen::Vector3d::UnitX();
  else if (axis == "-x") u = -Eigen::Vector3d::UnitX();
  else throw std::invalid_argument("up axis '" + axis + "': expected x, -x, y, -y, z or -z");
  // New z = u; new x = the old z (or old x when u is along z) made perpendicular to u.
  const Eigen::Vector3d f = std::abs(u.z()) > 0.5 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d x = (f - f.dot(u) * u).normalized();
  Eigen::Matrix3d R;
  R.row(0) = x.transpose();
  R.row(1) = u.cross(x).transpose();
  R.row(2) = u.transpose();
  return R;
}

Evaluation evaluate(std::vector<StampedPose> gt, std::vector<StampedPose> est, Pairing pairing, const EvalOptions& o) {
  const bool by_index = pairing == Pairing::ByIndex;
  if (o.up_axis != "z") {
    const Eigen::Matrix3d R = upAxisRotation(o.up_axis);
    for (auto* v : {&gt, &est})
      for (auto& p : *v) {
        p.T.linear() = R * p.T.linear();
        p.T.translation() = R * p.T.translation();
      }
  }
  Evaluation e;
  e.align = o.align;
  e.gt_poses = static_cast<int64_t>(gt.size());
  e.est_poses = static_cast<int64_t>(est.size());
  const Matched raw = by_index ? associateByIndex(gt, est) : associateByTime(gt, est, o.max_dt_s);
  if (raw.gt.size() < 3)
    throw std::runtime_error("only " + std::to_string(raw.gt.size()) + " of " +
                             std::to_string(est.size()) + " estimated poses matched the ground truth" +
                             (by_index ? std::string() : " within " + std::to_string(o.max_dt_s) +
                                                             " s (check the time base, or --max-dt)"));
  if (by_index && gt.size() != est.size())
    e.warnings.push_back("ground truth has " + std::to_string(gt.size()) + " poses, estimate " +
                         std::to_string(est.size()) + ": compared the first " +
                         std::to_string(raw.gt.size()));
  if (!by_index && raw.gt.size() < est.size())
    e.warnings.push_back(std::to_string(est.size() - raw.gt.size()) +
                         " estimated poses had no ground truth within " +
                         std::to_string(o.max_dt_s) + " s");
  e.alignment = alignment(raw, o.align);
  e.matched = applyToEstimate(raw, e.alignment);
  e.ate = ate(e.matched);
  e.rpe = rpe(e.matched, o.rpe);
  // The KITTI metric compares relative motions: alignment changes it only through the scale.
  // Segments over the whole ground truth when pairing by time (the devkit's frames); by
  // position there is no frame identity beyond the matched list.
  e.kitti = by_index ? kittiMetric(e.matched, o.segments) : kittiMetric(gt, e.matched, o.segments);
  e.z = vertical(e.matched);
  e.path_length_m = pathLength(e.matched);
  if (e.kitti.segments == 0)
    e.warnings.push_back("route (" + std::to_string(static_cast<int>(e.path_length_m)) +
                         " m) shorter than every KITTI segment length: pass shorter --segments");
  if (e.z.warped)
    e.warnings.push_back("estimated start and end of this closed route differ by " +
                         std::to_string(e.z.start_end_height_m) +
                         " m in height: above the 2 m at which a map is unusable for navigation");
  return e;
}

std::optional<std::string> nonFiniteMetric(const Evaluation& e) {
  const std::pair<const char*, const Stats*> stats[] = {{"ATE", &e.ate.stats},
                                                        {"RPE translation", &e.rpe.trans_m},
                                                        {"RPE translation %", &e.rpe.trans_pct},
                                                        {"RPE rotation", &e.rpe.rot_deg},
                                                        {"height error", &e.z.abs_err}};
  for (const auto& [name, s] : stats)
    for (double v : {s->rmse, s->mean, s->median, s->std, s->min, s->max})
      if (!std::isfinite(v)) return std::string(name);
  const std::pair<const char*, double> values[] = {{"KITTI t_rel", e.kitti.t_rel_pct},
                                                   {"KITTI r_rel", e.kitti.r_rel_deg_per_100m},
                                                   {"start-to-end height", e.z.start_end_height_m},
                                                   {"path length", e.path_length_m}};
  for (const auto& [name, v] : values)
    if (!std::isfinite(v)) return std::string(name);
  return std::nullopt;
}

namespace {

/// Pairs and evaluates two trajectory files (see evaluateFiles).
Evaluation evaluatePairedFiles(const fs::path& gt, const fs::path& est, const EvalOptions& o) {
  TrajectoryFormat fg, fe;
  const auto g = readTrajectory(gt, &fg);
  const auto e = readTrajectory(est, &fe);
  if (fg == TrajectoryFormat::Kitti && fe == TrajectoryFormat::Kitti) {
    // Both KITTI: pair by frame index (their utime), exactly.
    EvalOptions exact = o;
    exact.max_dt_s = 0;
    return evaluate(g, e, Pairing::ByTime, exact);
  }
  // One KITTI file has no time to match a TUM file with: pair by position.
  const bool one_kitti = fg == TrajectoryFormat::Kitti || fe == TrajectoryFormat::Kitti;
  return evaluate(g, e, one_kitti ? Pairing::ByIndex : Pairing::ByTime, o);
}

double largestCoordinate(const Matched& m) {
  double big = 0;
  for (const auto* list : {&m.gt, &m.est})
    for (const auto& p : *list) big = std::max(big, p.T.translation().cwiseAbs().maxCoeff());
  return big;
}

}  // namespace

Evaluation evaluateFiles(const fs::path& gt, const fs::path& est, const EvalOptions& o) {
  const Evaluation e = evaluatePairedFiles(gt, est, o);
  // A metric that overflows (coordinates near 1e300 square to infinity) is an error, not a number.
  if (const auto bad = nonFiniteMetric(e)) {
    char largest[32];
    std::snprintf(largest, sizeof largest, "%.3g", largestCoordinate(e.matched));
    throw std::runtime_error(est.string() + " against " + gt.string() + ": the " + *bad +
                             " metric is not finite: coordinates up to " + largest + " m are too large to compare");
  }
  return e;
}

Evaluation evaluateInFrameOf(const fs::path& gt, const fs::path& est, const fs::path& prior_gt,
                             const fs::path& prior_est, const EvalOptions& o, Evaluation* prior) {
  EvalOptions po = o;
  po.align = Align::SE3;
  const Evaluation p = evaluateFiles(prior_gt, prior_est, po);
  std::vector<StampedPose> placed = readTrajectory(est);
  for (auto& s : placed) s.T = p.alignment.apply(s.T);
  EvalOptions so = o;
  so.align = Align::None;
  Evaluation e = evaluate(readTrajectory(gt), std::move(placed), Pairing::ByTime, so);
  if (const auto bad = nonFiniteMetric(e))
    throw std::runtime_error(est.string() + " against " + gt.string() + ": the " + *bad + " metric is not finite");
  if (prior) *prior = p;
  return e;
}

namespace {
nlohmann::ordered_json statsJson(const Stats& s) {
  return {{"rmse", s.rmse}, {"mean", s.mean}, {"median", s.median}, {"std", s.std},
          {"min", s.min},   {"max", s.max},   {"n", s.n}};
}
}  // namespace

nlohmann::ordered_json toJson(const Evaluation& e) {
  nlohmann::ordered_json j;
  j["ate"] = statsJson(e.ate.stats);
  j["rpe"] = {{"delta", e.rpe.delta},
              {"unit", e.rpe.unit == DeltaUnit::Frames ? "frames" : "m"},
              {"trans_m", statsJson(e.rpe.trans_m)},
              {"trans_pct", statsJson(e.rpe.trans_pct)},
              {"rot_deg", statsJson(e.rpe.rot_deg)}};
  j["kitti"] = {{"t_rel_pct", e.kitti.t_rel_pct},
                {"r_rel_deg_per_100m", e.kitti.r_rel_deg_per_100m},
                {"segments", e.kitti.segments},
                {"segment_lengths_m", e.kitti.lengths}};
  j["z"] = {{"rmse", e.z.abs_err.rmse},
            {"max", e.z.abs_err.max},
            {"start_end_height_m", e.z.start_end_height_m},
            {"gt_start_end_height_m", e.z.gt_start_end_height_m},
            {"closed_route", e.z.closed_route},
            {"warped", e.z.warped}};
  j["path_length_m"] = e.path_length_m;
  j["alignment"] = {{"mode", toString(e.align)}, {"scale", e.alignment.s}};
  j["poses"] = {{"gt", e.gt_poses}, {"est", e.est_poses}, {"matched", e.ate.stats.n}};
  j["warnings"] = e.warnings;
  return j;
}

std::string toTable(const Evaluation& e) {
  std::string out;
  char b[256];
  auto row = [&](const char* name, const Stats& s, const char* unit) {
    std::snprintf(b, sizeof b, "%-14s %9.4f %9.4f %9.4f %9.4f %9.4f %9.4f %7lld  %s\n", name,
                  s.rmse, s.mean, s.median, s.std, s.min, s.max, static_cast<long long>(s.n), unit);
    out += b;
  };
  std::snprintf(b, sizeof b, "matched %lld of %lld estimated poses (%lld ground truth), alignment %s",
                static_cast<long long>(e.ate.stats.n), static_cast<long long>(e.est_poses),
                static_cast<long long>(e.gt_poses), toString(e.align));
  out += b;
  if (e.align == Align::Sim3) {
    std::snprintf(b, sizeof b, " (scale %.6f)", e.alignment.s);
    out += b;
  }
  std::snprintf(b, sizeof b, "; path %.1f m\n\n", e.path_length_m);
  out += b;
  out += "metric             rmse      mean    median       std       min       max       n\n";
  row("ATE", e.ate.stats, "m");
  std::snprintf(b, sizeof b, "RPE/%g%s", e.rpe.delta, e.rpe.unit == DeltaUnit::Frames ? "f" : "m");
  const std::string rpe_name = b;
  row((rpe_name + " t").c_str(), e.rpe.trans_m, "m");
  row((rpe_name + " t%").c_str(), e.rpe.trans_pct, "%");
  row((rpe_name + " r").c_str(), e.rpe.rot_deg, "deg");
  row("|z error|", e.z.abs_err, "m");
  std::snprintf(b, sizeof b,
                "\nKITTI metric (%lld segments): t_rel %.3f %%, r_rel %.4f deg/100 m\n",
                static_cast<long long>(e.kitti.segments), e.kitti.t_rel_pct,
                e.kitti.r_rel_deg_per_100m);
  out += b;
  std::snprintf(b, sizeof b, "height end - start: estimate %+.3f m, ground truth %+.3f m%s\n",
                e.z.start_end_height_m, e.z.gt_start_end_height_m,
                e.z.closed_route ? " (closed route)" : "");
  out += b;
  for (const auto& w : e.warnings) out += "WARNING: " + w + "\n";
  return out;
}

}  // namespace gcslam::eval
