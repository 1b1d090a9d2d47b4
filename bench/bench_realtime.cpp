// bench_realtime: one gcslam run folder against the clock (bench/realtime.sh makes them, issue 28).
// From timing.csv (what each module's handlers did between one scan and the next), per module and
// per scan: median, p99 and max; from resources.json the wall and CPU time (every thread) and the
// peak memory, and the real-time factor (the data's span over the wall time, above 1 is faster
// than the sensors); from octomap_rebuilds.csv the OctoMap's rebuilds, those during the run apart
// from the one at the end; from scancontext_timing.csv the loop verifications; from status.json
// what the modules dropped. With --target-rtf, the factor against it.
// Usage: bench_realtime RUN_DIR [--label NAME] [--target-rtf X]
#include <CLI/CLI.hpp>

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "gcslam/common/cli.hpp"
#include "gcslam/common/fs.hpp"
#include "results.hpp"

namespace fs = std::filesystem;

namespace {

/// The numbers in column `col` of a CSV file with a header (rows whose column `filter_col` is
/// `filter`, when given). Empty when the file is not there.
std::vector<double> column(const fs::path& csv, size_t col, size_t filter_col = 0, const std::string& filter = {}) {
  std::vector<double> out;
  std::ifstream in(csv);
  if (!in) return out;
  std::string line;
  std::getline(in, line);
  for (int64_t row = 2; std::getline(in, line); ++row) {
    std::vector<std::string> cells;
    std::stringstream ss(line);
    for (std::string c; std::getline(ss, c, ',');) cells.push_back(c);
    if (cells.size() <= std::max(col, filter_col))
      throw std::runtime_error(csv.string() + ": row " + std::to_string(row) + " has " + std::to_string(cells.size()) +
                               " values");
    if (!filter.empty() && cells[filter_col] != filter) continue;
    out.push_back(std::strtod(cells[col].c_str(), nullptr));
  }
  return out;
}

double maxOf(const std::vector<double>& v) {
  double m = 0;
  for (double x : v) m = std::max(m, x);
  return m;
}

void printTimes(const gcslam::bench::RunCost& c) {
  std::printf("per scan [ms]         median      p99      max   whole run [s]\n");
  const auto row = [&](const std::string& name) {
    const auto it = c.per_scan_ms.find(name);
    if (it == c.per_scan_ms.end()) return;
    std::printf("  %-16s %9.1f %8.1f %8.1f %12.2f\n", name.c_str(), it->second.first, it->second.second,
                c.per_scan_max_ms.at(name), 1e-3 * c.sum_ms.at(name));
  };
  row("input");
  for (const auto& [name, ms] : c.per_scan_ms)
    if (name != "input" && name != "total") row(name);
  row("total");
}

/// The rebuilds during the run and the one at the end (octomap_rebuilds.csv's at_end).
void printRebuilds(const fs::path& run, const nlohmann::json& status) {
  const fs::path csv = run / "octomap_rebuilds.csv";
  const std::vector<double> ms = column(csv, 3), blocks = column(csv, 0);
  if (ms.empty()) return;
  const std::vector<double> at_end = column(csv, 4);
  if (at_end.size() != ms.size()) throw std::runtime_error(csv.string() + ": no at_end column (an older run)");
  std::vector<double> during;
  double sum = 0;
  for (size_t i = 0; i < ms.size(); ++i)
    if (at_end[i] == 0) during.push_back(ms[i]), sum += ms[i];
  std::printf("OctoMap rebuilds during the run: %zu", during.size());
  if (!during.empty())
    std::printf(", median %.0f ms, max %.0f ms (%.1f s in all)", gcslam::bench::percentile(during, 0.5), maxOf(during),
                1e-3 * sum);
  const auto& mapping = status["modules"]["mapping"]["values"];
  if (mapping.is_object() && mapping.contains("rebuilds_held"))
    std::printf("; held back by the period %.0f times", mapping["rebuilds_held"].get<double>());
  std::printf("\n");
  for (size_t i = 0; i < ms.size(); ++i)
    if (at_end[i] != 0) std::printf("OctoMap rebuild at the end: %.0f blocks in %.0f ms\n", blocks[i], ms[i]);
}

void printVerification(const fs::path& run) {
  const std::vector<double> ms = column(run / "scancontext_timing.csv", 3, 1, "verify");
  if (ms.empty()) return;
  std::printf("loop verifications: %zu, median %.1f ms, p99 %.1f ms, max %.1f ms\n", ms.size(),
              gcslam::bench::percentile(ms, 0.5), gcslam::bench::percentile(ms, 0.99), maxOf(ms));
}

void printDrops(const nlohmann::json& status) {
  std::printf("dropped by the modules:");
  int64_t all = 0;
  for (const auto& [name, m] : status["modules"].items()) {
    const int64_t d = m.value("drops", int64_t(0));
    all += d;
    if (d > 0) std::printf(" %s %lld", name.c_str(), static_cast<long long>(d));
  }
  std::printf("%s\n", all == 0 ? " none" : "");
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"A gcslam run folder against the clock: per module per scan, real-time factor, CPU, rebuilds"};
  std::string run, label;
  double target_rtf = 0;
  app.add_option("RUN_DIR", run, "a gcslam run output folder")->required()->check(CLI::ExistingDirectory);
  app.add_option("--label", label, "what the run was (default: the folder's name)");
  app.add_option("--target-rtf", target_rtf, "the real-time factor it should reach (0: none)")->check(CLI::NonNegativeNumber);
  if (const auto code = gcslam::cli::parse(app, argc, argv)) return *code;
  try {
    const fs::path dir(run);
    const gcslam::bench::RunCost c = gcslam::bench::runCost(dir);
    const auto status = nlohmann::json::parse(gcslam::readFile(dir / "status.json"));
    std::printf("== %s (%s)\n", label.empty() ? dir.filename().c_str() : label.c_str(), dir.c_str());
    std::printf("data %.1f s (%lld scans), wall %.1f s: real-time factor %.2fx", c.data_s,
                static_cast<long long>(c.scans), c.wall_s, c.realTimeFactor());
    if (target_rtf > 0)
      std::printf(" (target at least %.1fx: %s)", target_rtf, c.realTimeFactor() >= target_rtf ? "met" : "missed");
    std::printf("\nCPU %.1f s over every thread: %.1f ms per scan, %.2f cores on average; peak RSS %.0f MiB\n", c.cpu_s,
                c.scans > 0 ? 1e3 * c.cpu_s / static_cast<double>(c.scans) : 0.0, c.wall_s > 0 ? c.cpu_s / c.wall_s : 0.0,
                c.peak_rss_mib);
    printTimes(c);
    printRebuilds(dir, status);
    printVerification(dir);
    printDrops(status);
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_realtime: %s: %s\n", run.c_str(), e.what());
    return gcslam::cli::kExitFailure;
  }
}
