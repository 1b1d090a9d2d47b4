// bench_results: RESULTS.md, results.json and the plots of `scripts/bench` from its work folder.
//   bench_results --work WORK --out docs/results [--data ../shared/data]
// results.hpp describes what WORK holds. Every output is written atomically.
#include <CLI/CLI.hpp>
#include <cstdio>

#include "gcslam/common/cli.hpp"
#include "gcslam/common/fs.hpp"
#include "results.hpp"

namespace fs = std::filesystem;

int main(int argc, char** argv) {
  CLI::App app{"The tables, plots and results.json of scripts/bench"};
  std::string work, out, data = "../shared/data";
  app.add_option("--work", work, "the work folder scripts/bench filled")->required()->check(CLI::ExistingDirectory);
  app.add_option("--out", out, "where RESULTS.md, results.json and the PNGs go")->required();
  app.add_option("--data", data, "the real data folder (its peers/ give the peer rows)");
  if (const auto code = gcslam::cli::parse(app, argc, argv)) return *code;
  try {
    const auto results = gcslam::bench::collect(work, data);
    fs::create_directories(out);
    const auto plots = gcslam::bench::writePlots(results, out);
    gcslam::writeFileAtomic(fs::path(out) / "results.json", gcslam::bench::toJson(results).dump(2) + "\n");
    gcslam::writeFileAtomic(fs::path(out) / "RESULTS.md", gcslam::bench::resultsMarkdown(results, plots));
    std::printf("bench_results: %s/RESULTS.md, results.json and %zu plots\n", out.c_str(), plots.size());
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_results: %s\n", e.what());
    return gcslam::cli::kExitFailure;
  }
}
