#pragma once
// Trajectory files: TUM (`t x y z qx qy qz qw`, t in seconds) and KITTI (12 numbers a line,
// row-major 3x4 [R|t], no time). Writers are atomic.
#include <filesystem>
#include <vector>

#include "gcslam/common/types.hpp"

namespace gcslam {

/// Throws std::runtime_error naming the file and line on malformed input. Comment lines
/// starting with '#' and blank lines are skipped.
std::vector<StampedPose> readTum(const std::filesystem::path& path);
/// KITTI has no time: utime is the line index times 100 ms (10 Hz).
std::vector<StampedPose> readKitti(const std::filesystem::path& path);

void writeTum(const std::filesystem::path& path, const std::vector<StampedPose>& poses);
void writeKitti(const std::filesystem::path& path, const std::vector<StampedPose>& poses);

/// Sum of the distances between consecutive positions [m].
double pathLength(const std::vector<StampedPose>& poses);

}  // namespace gcslam
