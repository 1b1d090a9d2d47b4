#pragma once
// PNG plots through gnuplot (Debian's gnuplot-nox, cairo terminal): the data and the script
// are written beside the images, so a plot can be restyled and re-run by hand.
#include <filesystem>
#include <string>
#include <vector>

#include "gcslam/eval/evaluation.hpp"

namespace gcslam::eval {

/// Writes trajectory_top.png (x-y of estimate and ground truth), z_vs_distance.png and
/// ate_over_time.png into `dir` (created). Returns the images written. Throws
/// std::runtime_error if gnuplot is missing or fails.
std::vector<std::filesystem::path> writeTrajectoryPlots(const Evaluation& e,
                                                        const std::filesystem::path& dir,
                                                        const std::string& title = "");

/// The first lines of a PNG plot script (size, output, title, axis labels, grid).
std::string gnuplotHeader(const std::filesystem::path& png, const std::string& title, const std::string& xlabel,
                          const std::string& ylabel);
/// Runs gnuplot on `script`; throws with gnuplot's error output if it fails or is missing.
void runGnuplot(const std::filesystem::path& script);

/// processing_time.png from a run's timing.csv (total_ms against scan index).
std::filesystem::path writeTimingPlot(const std::filesystem::path& timing_csv,
                                      const std::filesystem::path& dir);

}  // namespace gcslam::eval
