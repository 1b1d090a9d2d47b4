#include "gcslam/eval/report.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "gcslam/common/fs.hpp"
#include "gcslam/eval/metrics.hpp"
#include "gcslam/eval/significance.hpp"

namespace gcslam::eval {
namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {

struct Run {
  std::string name;
  fs::path dir;
  json metrics, resources, status;
  std::vector<double> scan_ms;  ///< total_ms of timing.csv
};

json readJsonIf(const fs::path& p) {
  if (!fs::exists(p)) return json();
  try {
    return json::parse(readFile(p));
  } catch (const std::exception& e) {
    throw std::runtime_error(p.string() + ": not valid JSON: " + e.what());
  }
}

std::vector<double> readTimingTotals(const fs::path& p) {
  std::vector<double> out;
  std::ifstream in(p);
  std::string line;
  if (!std::getline(in, line)) return out;
  // The total_ms column, wherever it is.
  int col = -1, k = 0;
  std::stringstream hs(line);
  for (std::string h; std::getline(hs, h, ','); ++k)
    if (h == "total_ms") col = k;
  if (col < 0) return out;
  while (std::getline(in, line)) {
    std::stringstream ss(line);
    std::string v;
    for (int i = 0; i <= col && std::getline(ss, v, ','); ++i) {
    }
    try {
      out.push_back(std::stod(v));
    } catch (...) {
    }
  }
  return out;
}

Run loadRun(const fs::path& dir) {
  Run r;
  r.dir = dir;
  r.name = fs::absolute(dir).lexically_normal().filename().string();
  if (r.name.empty()) r.name = fs::absolute(dir).lexically_normal().parent_path().filename().string();
  r.metrics = readJsonIf(dir / "metrics.json");
  r.resources = readJsonIf(dir / "resources.json");
  r.status = readJsonIf(dir / "status.json");
  r.scan_ms = readTimingTotals(dir / "timing.csv");
  if (r.metrics.is_null() && r.status.is_null() && r.resources.is_null())
    throw std::runtime_error(dir.string() + " holds no run outputs (metrics.json, status.json, "
                                            "resources.json): is it a `gcslam run --out` folder?");
  return r;
}

std::optional<double> at(const json& j, const std::vector<std::string>& path) {
  const json* p = &j;
  for (const auto& k : path) {
    if (!p->is_object() || !p->contains(k)) return std::nullopt;
    p = &(*p)[k];
  }
  if (!p->is_number()) return std::nullopt;
  return p->get<double>();
}

std::string fmt(std::optional<double> v, int decimals) {
  if (!v) return "-";
  char b[64];
  std::snprintf(b, sizeof b, "%.*f", decimals, *v);
  return b;
}

struct Metric {
  const char* label;
  std::vector<std::string> path;  ///< in metrics.json, or "resources"/"status" first
  int decimals;
};

const std::vector<Metric>& metricList() {
  static const std::vector<Metric> m = {
      {"ATE RMSE [m]", {"ate", "rmse"}, 3},
      {"RPE trans mean [%]", {"rpe", "trans_pct", "mean"}, 3},
      {"KITTI t_rel [%]", {"kitti", "t_rel_pct"}, 3},
      {"KITTI r_rel [deg/100 m]", {"kitti", "r_rel_deg_per_100m"}, 4},
      {"z RMSE [m]", {"z", "rmse"}, 3},
      {"end - start height [m]", {"z", "start_end_height_m"}, 3},
  };
  return m;
}

double median(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

std::string relativeTo(const fs::path& target, const fs::path& report) {
  return fs::relative(fs::absolute(target), fs::absolute(report).parent_path()).string();
}

using Variants = std::vector<std::pair<std::string, std::vector<Run>>>;

/// The table of runs side by side, then one section per run with its warnings and plots.
void writeRunsSection(const std::vector<Run>& runs, const fs::path& output, std::ostringstream& md) {
  md << "## Runs\n\n| run | path [m] |";
  for (const auto& m : metricList()) md << " " << m.label << " |";
  md << " scans | median ms/scan | CPU [%] | peak RSS [MiB] |\n|---|---|";
  for (size_t i = 0; i < metricList().size(); ++i) md << "---|";
  md << "---|---|---|---|\n";
  for (const auto& r : runs) {
    md << "| " << r.name << " | " << fmt(at(r.metrics, {"path_length_m"}), 1) << " |";
    for (const auto& m : metricList()) md << " " << fmt(at(r.metrics, m.path), m.decimals) << " |";
    md << " " << fmt(at(r.status, {"input", "scans"}), 0) << " | "
       << (r.scan_ms.empty() ? "-" : fmt(median(r.scan_ms), 2)) << " | "
       << fmt(at(r.resources, {"cpu_percent"}), 0) << " | "
       << fmt(at(r.resources, {"peak_rss_mib"}), 0) << " |\n";
  }
  for (const auto& r : runs) {
    md << "\n## " << r.name << "\n\n";
    if (r.status.contains("input")) {
      md << "- input: " << r.status["input"].value("source", "?") << "\n";
      if (r.status.contains("trajectory"))
        md << "- trajectory from: "
           << (r.status["trajectory"].value("source", "").empty()
                   ? std::string("none")
                   : r.status["trajectory"].value("source", ""))
           << "\n";
    }
    if (r.metrics.is_null()) md << "- no metrics.json (run without --gt)\n";
    if (r.metrics.contains("warnings"))
      for (const auto& w : r.metrics["warnings"]) md << "- **warning**: " << w.get<std::string>() << "\n";
    for (const char* png : {"trajectory_top.png", "z_vs_distance.png", "ate_over_time.png",
                            "processing_time.png"}) {
      const fs::path p = r.dir / "plots" / png;
      if (fs::exists(p)) md << "\n![" << png << "](" << relativeTo(p, output) << ")\n";
    }
  }
}

/// One table row: mean +- sample std of each variant, and the paired tests against the first.
void writeVariantRow(const Variants& variants, const Metric& m, std::ostringstream& md) {
  std::vector<std::vector<double>> values;
  bool complete = true;
  for (const auto& [name, rs] : variants) {
    std::vector<double> v;
    for (const auto& r : rs) {
      const auto x = at(r.metrics, m.path);
      if (!x) complete = false;
      else v.push_back(*x);
    }
    values.push_back(v);
  }
  md << "| " << m.label << " |";
  for (const auto& v : values) {
    const Stats s = statsOf(v);
    // Sample standard deviation across seeds.
    const double sd = v.size() > 1 ? s.std * std::sqrt(v.size() / (v.size() - 1.0)) : 0;
    md << " " << (v.empty() ? "-" : fmt(s.mean, m.decimals) + " +- " + fmt(sd, m.decimals)) << " |";
  }
  for (size_t i = 1; i < values.size(); ++i) {
    if (!complete || values[i].size() != values[0].size()) {
      md << " - | - |";
      continue;
    }
    const auto w = wilcoxonSignedRank(values[i], values[0]);
    const auto t = pairedTTest(values[i], values[0]);
    md << " " << fmt(w.p_value, 4) << " | " << fmt(t.p_value, 4) << " |";
  }
  md << "\n";
}

/// Variants over seeds: one row per metric.
void writeVariantsSection(const Variants& variants, std::ostringstream& md) {
  const size_t seeds = variants[0].second.size();
  md << "\n## Variants over " << seeds << " seed" << (seeds == 1 ? "" : "s")
     << "\n\nmean +- std per metric; p-values of paired tests (same seed) of each variant "
        "against "
     << variants[0].first << ": Wilcoxon signed-rank (exact without ties) and paired t.\n\n";
  md << "| metric |";
  for (const auto& [name, rs] : variants) md << " " << name << " |";
  for (size_t i = 1; i < variants.size(); ++i) md << " p Wilcoxon " << variants[i].first << " | p t " << variants[i].first << " |";
  md << "\n|---|";
  for (size_t i = 0; i < variants.size(); ++i) md << "---|";
  for (size_t i = 1; i < variants.size(); ++i) md << "---|---|";
  md << "\n";
  for (const auto& m : metricList()) writeVariantRow(variants, m, md);
}

}  // namespace

ReportOptions::Variant parseVariant(const std::string& text) {
  const auto eq = text.find('=');
  if (eq == std::string::npos || eq == 0 || eq + 1 == text.size())
    throw std::invalid_argument("--variant '" + text + "': expected NAME=DIR1,DIR2,...");
  ReportOptions::Variant v;
  v.name = text.substr(0, eq);
  std::stringstream ss(text.substr(eq + 1));
  for (std::string d; std::getline(ss, d, ',');)
    if (!d.empty()) v.runs.emplace_back(d);
  return v;
}

int writeReport(const ReportOptions& o) {
  std::vector<Run> runs;
  for (const auto& d : o.runs) runs.push_back(loadRun(d));
  Variants variants;
  for (const auto& v : o.variants) {
    std::vector<Run> rs;
    for (const auto& d : v.runs) rs.push_back(loadRun(d));
    variants.emplace_back(v.name, std::move(rs));
  }
  if (runs.empty() && variants.empty()) throw std::runtime_error("no run directories given");
  for (size_t i = 1; i < variants.size(); ++i)
    if (variants[i].second.size() != variants[0].second.size())
      throw std::runtime_error("variant " + variants[i].first + " has " +
                               std::to_string(variants[i].second.size()) + " runs, " +
                               variants[0].first + " has " +
                               std::to_string(variants[0].second.size()) +
                               ": paired tests need one run per seed in each");
  std::ostringstream md;
  md << "# GC-SLAM run report\n\n";
  if (!runs.empty()) writeRunsSection(runs, o.output, md);
  if (!variants.empty()) writeVariantsSection(variants, md);
  writeFileAtomic(o.output, md.str());
  size_t n = runs.size();
  for (const auto& v : variants) n += v.second.size();
  return static_cast<int>(n);
}

}  // namespace gcslam::eval
