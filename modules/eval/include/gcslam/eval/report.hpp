#pragma once
// `gcslam report`: one markdown report for one run, several runs side by side, or variants over
// several seeds (mean, std, and paired Wilcoxon and t tests against the first variant).
#include <filesystem>
#include <string>
#include <vector>

namespace gcslam::eval {

struct ReportOptions {
  std::vector<std::filesystem::path> runs;  ///< run directories (gcslam run --out)
  struct Variant {
    std::string name;
    std::vector<std::filesystem::path> runs;  ///< one per seed, in the same seed order
  };
  std::vector<Variant> variants;
  std::filesystem::path output = "report.md";
};

/// Parses "NAME=DIR1,DIR2,..." (for --variant). Throws std::invalid_argument.
ReportOptions::Variant parseVariant(const std::string& text);

/// Writes the report atomically; returns the number of runs it covers. Throws
/// std::runtime_error naming a directory that holds no run outputs.
int writeReport(const ReportOptions& o);

}  // namespace gcslam::eval
