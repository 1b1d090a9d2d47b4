#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>

#include "gcslam/common/fs.hpp"
#include "gcslam/eval/report.hpp"
#include "gcslam/eval/resources.hpp"

using namespace gcslam;
namespace fs = std::filesystem;

namespace {
fs::path fakeRun(const fs::path& root, const std::string& name, double ate, double t_rel, double scan_ms = 12.0,
                 const std::string& warning = "") {
  const fs::path d = root / name;
  fs::create_directories(d);
  nlohmann::json m;
  m["ate"] = {{"rmse", ate}};
  m["rpe"] = {{"trans_pct", {{"mean", 1.0}}}};
  m["kitti"] = {{"t_rel_pct", t_rel}, {"r_rel_deg_per_100m", 0.2}};
  m["z"] = {{"rmse", 0.1}, {"start_end_height_m", 0.5}};
  m["path_length_m"] = 3000.0;
  m["warnings"] = nlohmann::json::array();
  if (!warning.empty()) m["warnings"].push_back(warning);
  writeFileAtomic(d / "metrics.json", m.dump());
  writeFileAtomic(d / "resources.json", R"({"cpu_percent": 95.0, "peak_rss_mib": 210.0})");
  writeFileAtomic(d / "status.json", R"({"input": {"source": "sim", "scans": 100}})");
  // Three scans: the median of the total column is `scan_ms`.
  char timing[160];
  std::snprintf(timing, sizeof timing, "scan,utime,input_ms,total_ms\n0,1,1.0,%.1f\n1,2,1.0,%.1f\n2,3,1.0,%.1f\n",
                scan_ms - 2, scan_ms, scan_ms + 18);
  writeFileAtomic(d / "timing.csv", timing);
  return d;
}
}  // namespace

TEST(Report, RunsSideBySideAndVariantsWithTests) {
  const fs::path root = fs::temp_directory_path() / "gcslam_report_test";
  fs::remove_all(root);
  eval::ReportOptions o;
  o.runs = {fakeRun(root, "baseline", 1.25, 1.5, 12.0, "height warped by 2.4 m"),
            fakeRun(root, "gravity", 0.25, 0.75, 20.0)};
  for (int seed = 0; seed < 6; ++seed) {
    o.variants.resize(2);
    o.variants[0].name = "A";
    o.variants[1].name = "B";
    o.variants[0].runs.push_back(fakeRun(root, "A_seed" + std::to_string(seed), 1.0 + 0.1 * seed, 1.0));
    o.variants[1].runs.push_back(fakeRun(root, "B_seed" + std::to_string(seed), 0.5 + 0.1 * seed, 1.0));
  }
  o.output = root / "report.md";
  EXPECT_EQ(eval::writeReport(o), 14);
  const std::string md = readFile(o.output);
  // Each run's whole row: its metrics, scans, median ms/scan from timing.csv, CPU and RSS.
  EXPECT_NE(md.find("| baseline | 3000.0 | 1.250 | 1.000 | 1.500 | 0.2000 | 0.100 | 0.500 | 100 | 12.00 | 95 | 210 |\n"),
            std::string::npos)
      << md;
  EXPECT_NE(md.find("| gravity | 3000.0 | 0.250 | 1.000 | 0.750 | 0.2000 | 0.100 | 0.500 | 100 | 20.00 | 95 | 210 |\n"),
            std::string::npos)
      << md;
  // The warning sits in its own run's section, not the other's.
  const size_t baseline_section = md.find("## baseline"), gravity_section = md.find("## gravity");
  const size_t warning = md.find("- **warning**: height warped by 2.4 m");
  ASSERT_NE(warning, std::string::npos) << md;
  EXPECT_GT(warning, baseline_section);
  EXPECT_LT(warning, gravity_section);
  // B is 0.5 m better on every seed: exact Wilcoxon p = 2/64 (constant difference: t p = 0).
  EXPECT_NE(md.find("| ATE RMSE [m] | 1.250 +- 0.187 | 0.750 +- 0.187 | 0.0312 | 0.0000 |"),
            std::string::npos)
      << md;
  // Metrics that do not differ between the variants: p = 1 for both tests.
  EXPECT_NE(md.find("| KITTI t_rel [%] | 1.000 +- 0.000 | 1.000 +- 0.000 | 1.0000 | 1.0000 |"), std::string::npos) << md;
  EXPECT_NE(md.find("## Variants over 6 seeds"), std::string::npos) << md;
  EXPECT_THROW(eval::parseVariant("nodirs"), std::invalid_argument);
  const auto v = eval::parseVariant("B=d1,d2,,d3");
  EXPECT_EQ(v.name, "B");
  EXPECT_EQ(v.runs.size(), 3u);
  o.runs.push_back(root / "empty");
  fs::create_directories(root / "empty");
  EXPECT_THROW(eval::writeReport(o), std::runtime_error);
}

TEST(Resources, SamplesThisProcess) {
  eval::ResourceMonitor m;
  std::vector<double> burn(2'000'000, 1.0);
  double acc = 0;
  for (int k = 0; k < 20; ++k)
    for (double& x : burn) acc += (x *= 1.0000001);
  m.sample();
  const auto r = m.finish();
  EXPECT_GT(r.peak_rss_mib, 10);  // the 16 MB vector
  EXPECT_GT(r.user_s + r.sys_s, 0);
  EXPECT_GT(r.cpu_percent, 10);
  EXPECT_EQ(r.samples, 3);  // at construction, the one taken, and at finish()
  volatile double sink = acc;  // keeps the work from being optimised away
  (void)sink;
}
