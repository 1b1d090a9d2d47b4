#include "gcslam/odometry/flat_grid.hpp"

namespace gcslam::odometry {

void FlatGrid::build(const std::vector<Eigen::Vector3f>& pts, float cell) {
  pts_.clear();
  index_.clear();
  if (pts.empty()) return;
  float x0 = pts[0].x(), y0 = pts[0].y(), x1 = x0, y1 = y0;
  for (const auto& q : pts)
    x0 = std::min(x0, q.x()), x1 = std::max(x1, q.x()), y0 = std::min(y0, q.y()), y1 = std::max(y1, q.y());
  // A wide cloud gets wider cells (still correct: only the runs get longer), the grid at most
  // kMaxCells.
  constexpr double kMaxCells = 1 << 20;
  const double span = std::max(double(x1 - x0), double(y1 - y0));
  cell_ = std::max(cell, static_cast<float>(span / std::sqrt(kMaxCells) * 1.001));
  inv_ = 1.f / cell_;
  x0_ = x0, y0_ = y0;
  nx_ = static_cast<int>((x1 - x0) * inv_) + 1;
  ny_ = static_cast<int>((y1 - y0) * inv_) + 1;
  start_.assign(static_cast<size_t>(nx_) * ny_ + 1, 0);
  cell_of_.resize(pts.size());
  for (size_t i = 0; i < pts.size(); ++i) {
    const int cx = std::min(static_cast<int>((pts[i].x() - x0) * inv_), nx_ - 1);
    const int cy = std::min(static_cast<int>((pts[i].y() - y0) * inv_), ny_ - 1);
    ++start_[(cell_of_[i] = cy * nx_ + cx) + 1];
  }
  for (size_t c = 1; c < start_.size(); ++c) start_[c] += start_[c - 1];
  next_.assign(start_.begin(), start_.end() - 1);
  index_.resize(pts.size());
  pts_.resize(pts.size());
  for (size_t i = 0; i < pts.size(); ++i) {
    const int at = next_[cell_of_[i]]++;
    index_[at] = static_cast<int>(i);
    pts_[at] = pts[i];
  }
}

}  // namespace gcslam::odometry
