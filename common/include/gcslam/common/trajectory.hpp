#pragma once
// Trajectory files: TUM (`t x y z qx qy qz qw`, t in seconds) and KITTI (12 numbers a line,
// row-major 3x4 [R|t], no time; or a frame index and those 12). Writers are atomic.
#include <filesystem>
#include <vector>

#include "gcslam/common/types.hpp"

namespace gcslam {

/// Throws std::runtime_error naming the file and line on malformed input. Comment lines
/// starting with '#' and blank lines are skipped.
std::vector<StampedPose> readTum(const std::filesystem::path& path);
/// KITTI has no time: utime is the frame index times 100 ms (10 Hz). The frame index is the
/// line's position, or its first number when a line has 13 (the "index + 3x4" variant).
std::vector<StampedPose> readKitti(const std::filesystem::path& path);

void writeTum(const std::filesystem::path& path, const std::vector<StampedPose>& poses);
void writeKitti(const std::filesystem::path& path, const std::vector<StampedPose>& poses);

/// Sum of the distances between consecutive positions [m].
double pathLength(const std::vector<StampedPose>& poses);

}  // namespace gcslam
