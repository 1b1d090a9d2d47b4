#pragma once
// Nearest neighbours in the horizontal plane, for the elevation self-calibration's ground.
#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <utility>
#include <vector>

namespace gcslam::odometry {

/// The points' horizontal positions (x, y) in square cells of side `cell`: a dense grid over
/// their bounding box, row by row, each cell a run of one array of the points (copied in cell
/// order). Every point within max_dist of a query lies in the rows and columns of cells within
/// max_dist, so a query reads a contiguous run per row. A keyframe's ground is near flat and
/// dense (a point per ground_voxel_m), which a k-d tree over three coordinates serves several
/// times slower. Distances are those of PointTree (float, squared, the bound inclusive), so the
/// same neighbours are found. The points must be finite.
class FlatGrid {
 public:
  FlatGrid() = default;
  FlatGrid(const std::vector<Eigen::Vector3f>& pts, float cell) { build(pts, cell); }
  /// Puts `pts` in cells of side `cell` (at least), in place of what the grid held. A grid kept
  /// and built again reuses its arrays: they are up to a megabyte each, and glibc maps and unmaps
  /// blocks that large, so a fresh grid pays for every page again (a fault each).
  void build(const std::vector<Eigen::Vector3f>& pts, float cell);

  /// Index of the nearest point within max_dist of (x, y), or -1.
  int nearest(float x, float y, float max_dist) const {
    int best = -1;
    float best_d2 = max_dist * max_dist;
    visit(x, y, max_dist, [&](int at, float d2) {
      if (d2 < best_d2 || (d2 == best_d2 && best < 0)) best_d2 = d2, best = index_[at];
    });
    return best;
  }

  /// The k nearest points within max_dist of (x, y), in no order; returns how many.
  int nearest(float x, float y, int k, float max_dist, std::vector<Eigen::Vector3f>* out) const {
    // The candidates go to a buffer sized for all the cells' points first, the write pointer
    // advanced by the comparison (a push behind a branch each was a quarter of the query's time).
    size_t candidates = 0;
    visitRuns(x, y, max_dist, [&](int begin, int end) { candidates += static_cast<size_t>(end - begin); });
    if (found_.size() < 2 * candidates) found_.resize(2 * candidates);
    if (bucket_.size() < candidates) bucket_.resize(candidates);
    std::pair<float, int>* const first = found_.data();
    std::pair<float, int>* last = first;
    const float r2 = max_dist * max_dist;
    visit(x, y, max_dist, [&](int at, float d2) {
      *last = {d2, at};
      last += d2 <= r2;
    });
    const std::ptrdiff_t m = last - first, n = std::min<std::ptrdiff_t>(m, std::max(k, 0));
    out->resize(static_cast<size_t>(n));
    Eigen::Vector3f* o = out->data();
    if (n == m) {
      for (std::ptrdiff_t j = 0; j < n; ++j) o[j] = pts_[first[j].second];
    } else if (n > 0) {
      // The n nearest without sorting all of them: the squared distances in kBuckets even
      // buckets over [0, r2]; those in the buckets below the one that holds the n-th are in, and
      // only that bucket's are selected among (std::nth_element over all of them was more than
      // the rest of the query together).
      int count[kBuckets] = {};
      const float scale = r2 > 0 ? kBuckets / r2 : 0.f;  // r2 = 0: every candidate at 0
      for (std::ptrdiff_t j = 0; j < m; ++j) {
        // In [0, kBuckets]; a radius so small that the scale overflows gives inf or NaN (0 x inf),
        // which go to the last bucket (all of them then: the selection is nth_element's alone).
        const float v = first[j].first * scale;
        const int b = v < kBuckets ? static_cast<int>(v) : kBuckets - 1;
        bucket_[j] = static_cast<uint8_t>(b);
        ++count[b];
      }
      int t = 0;
      std::ptrdiff_t below = 0;
      while (below + count[t] < n) below += count[t++];
      std::pair<float, int>* tie = last;  // the n-th's bucket, after the candidates (found_ has room)
      std::ptrdiff_t in = 0;
      for (std::ptrdiff_t j = 0; j < m; ++j) {
        const int b = bucket_[j], at = first[j].second;
        o[in] = pts_[at];
        in += b < t;
        *tie = {first[j].first, at};
        tie += b == t;
      }
      std::nth_element(last, last + (n - below), tie);
      for (std::pair<float, int>* q = last; q < last + (n - below); ++q) o[in++] = pts_[q->second];
    }
    return static_cast<int>(n);
  }

 private:
  /// fn(begin, end) for the run of positions (in cell order) of each row of cells within
  /// max_dist of (x, y) along x and along y.
  template <class Fn>
  inline __attribute__((always_inline)) void visitRuns(float x, float y, float max_dist, Fn&& fn) const {
    if (pts_.empty()) return;
    const float reach = max_dist + 1e-3f * cell_;  // a point at max_dist is not lost to rounding
    const float fx0 = (x - reach - x0_) * inv_, fx1 = (x + reach - x0_) * inv_;
    const float fy0 = (y - reach - y0_) * inv_, fy1 = (y + reach - y0_) * inv_;
    if (!(fx1 >= 0.f && fx0 < float(nx_) && fy1 >= 0.f && fy0 < float(ny_))) return;  // none near (or NaN)
    // Truncation is the floor from 0 on; the bounds are inside the grid from here.
    const int gx0 = fx0 > 0.f ? static_cast<int>(fx0) : 0, gx1 = std::min(static_cast<int>(fx1), nx_ - 1);
    const int gy0 = fy0 > 0.f ? static_cast<int>(fy0) : 0, gy1 = std::min(static_cast<int>(fy1), ny_ - 1);
    for (int gy = gy0; gy <= gy1; ++gy) fn(start_[gy * nx_ + gx0], start_[gy * nx_ + gx1 + 1]);
  }
  /// fn(position in cell order, squared distance) for every point in those rows' runs.
  template <class Fn>
  inline __attribute__((always_inline)) void visit(float x, float y, float max_dist, Fn&& fn) const {
    visitRuns(x, y, max_dist, [&](int begin, int end) {
      for (int at = begin; at < end; ++at) {
        const float dx = x - pts_[at].x(), dy = y - pts_[at].y();
        float d2 = dx * dx;
        d2 += dy * dy;
        fn(at, d2);
      }
    });
  }
  float cell_ = 1, inv_ = 1, x0_ = 0, y0_ = 0;
  int nx_ = 0, ny_ = 0;
  std::vector<int> start_, index_;     ///< a cell's run in index_ and pts_; the points' indices
  std::vector<int> cell_of_, next_;    ///< build's: each point's cell, each cell's next free place
  std::vector<Eigen::Vector3f> pts_;  ///< the points in cell order
  static constexpr int kBuckets = 32;
  mutable std::vector<std::pair<float, int>> found_;  ///< a query's scratch (one query at a time), never shrunk
  mutable std::vector<uint8_t> bucket_;              ///< a query's candidates' buckets
};

}  // namespace gcslam::odometry
