#include "gcslam/odometry/features.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>

#include "gcslam/common/parallel.hpp"

namespace gcslam::odometry {

namespace {
constexpr size_t kMinRingPoints = 30;  ///< shorter rings give no features
/// A time step along a ring beyond this many median steps is a gap of missing returns.
constexpr float kGapMedianSteps = 1.5f;
constexpr float kMinTimeStepS = 1e-7f;  ///< [s] floor of the median step (rings without times)
}  // namespace

double ringCurvature(const std::vector<Eigen::Vector3f>& ring, size_t i) {
  Eigen::Vector3f d = Eigen::Vector3f::Zero();
  for (int k = 1; k <= kCurvatureNeighbours; ++k) d += ring[i - k] + ring[i + k] - 2 * ring[i];
  return d.squaredNorm();
}

std::vector<Eigen::Vector3f> voxelDownsample(const std::vector<Eigen::Vector3f>& pts, double voxel) {
  // Open addressing on the packed voxel key (linear probing, load <= 0.5): a node-based set
  // allocates per point and took 5-8 ms for a 120k-point KITTI cloud.
  std::vector<Eigen::Vector3f> out;
  if (pts.empty()) return out;
  out.reserve(pts.size());
  int bits = 4;
  while ((size_t{1} << bits) < 2 * pts.size()) ++bits;
  const size_t cap = size_t{1} << bits;
  constexpr uint64_t kEmpty = ~uint64_t{0};
  // Kept per thread: a fresh 2 MB table per call costs more in page faults than the work.
  thread_local std::vector<uint64_t> table;
  table.assign(cap, kEmpty);
  const double inv = 1.0 / voxel;
  uint64_t last = kEmpty;  // neighbours along a ring often share a voxel: skip the table
  for (const auto& p : pts) {
    const uint64_t x = static_cast<uint64_t>(static_cast<int64_t>(std::floor(p.x() * inv))) & 0x1FFFFF;
    const uint64_t y = static_cast<uint64_t>(static_cast<int64_t>(std::floor(p.y() * inv))) & 0x1FFFFF;
    const uint64_t z = static_cast<uint64_t>(static_cast<int64_t>(std::floor(p.z() * inv))) & 0x1FFFFF;
    const uint64_t key = (x << 42) | (y << 21) | z;  // < 2^63, never kEmpty
    if (key == last) continue;
    last = key;
    // Fibonacci hashing: the top bits of the product depend on every bit of the key.
    size_t h = static_cast<size_t>((key * 0x9E3779B97F4A7C15ull) >> (64 - bits));
    while (table[h] != kEmpty && table[h] != key) h = (h + 1) & (cap - 1);
    if (table[h] == kEmpty) {
      table[h] = key;
      out.push_back(p);
    }
  }
  return out;
}

namespace {

constexpr size_t K = kCurvatureNeighbours;

/// Missing returns: neighbours across a gap in the ring are not neighbours, so no feature
/// within K points of a gap (a single missing return: 1.5 times the median time step; it
/// skews the neighbour sum by K point spacings and passes for an edge).
void markGaps(const std::vector<LidarPoint>& points, const std::vector<size_t>& idx, std::vector<float>& steps,
              std::vector<float>& sorted, std::vector<char>& picked) {
  const size_t n = idx.size();
  steps.resize(n - 1);
  for (size_t k = 0; k + 1 < n; ++k) steps[k] = points[idx[k + 1]].t - points[idx[k]].t;
  sorted = steps;
  std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
  const float gap = kGapMedianSteps * std::max(sorted[sorted.size() / 2], kMinTimeStepS);
  for (size_t k = 0; k + 1 < n; ++k)
    if (steps[k] > gap)
      for (size_t j = (k >= K - 1 ? k - (K - 1) : 0); j <= std::min(n - 1, k + K); ++j) picked[j] = 1;
}

/// Occlusion boundaries (a large range step to the next point: the farther side is hidden
/// behind the nearer one from other viewpoints; with reject_silhouettes the nearer side too)
/// and beams nearly parallel to the surface (both neighbours far in range).
void markOcclusions(const std::vector<float>& range, const FeatureParams& p, std::vector<char>& picked) {
  const size_t n = range.size();
  for (size_t k = K; k + K + 1 < n; ++k) {
    const float d = range[k + 1] - range[k];
    if (std::abs(d) > p.occlusion_jump_m) {
      if (d > 0 || p.reject_silhouettes) {
        for (size_t j = k + 1; j <= k + K; ++j) picked[j] = 1;
      }
      if (d < 0 || p.reject_silhouettes) {
        for (size_t j = k - (K - 1); j <= k; ++j) picked[j] = 1;
      }
    }
    const float dl = std::abs(range[k] - range[k - 1]), dr = std::abs(range[k + 1] - range[k]);
    if (dl > p.parallel_ratio * range[k] && dr > p.parallel_ratio * range[k]) picked[k] = 1;
  }
}

/// Per sector: up to edges_per_sector sharpest points above edge_threshold (kept K points
/// apart), every point below plane_threshold as planar.
void selectInSectors(const std::vector<Eigen::Vector3f>& ring, const std::vector<double>& curv,
                     std::vector<char>& picked, const FeatureParams& p, Features& f) {
  const size_t n = ring.size();
  std::vector<size_t> order;
  for (int s = 0; s < p.sectors; ++s) {
    const size_t b = K + (n - 2 * K) * s / p.sectors, e = K + (n - 2 * K) * (s + 1) / p.sectors;
    if (e <= b) continue;
    order.resize(e - b);
    std::iota(order.begin(), order.end(), b);
    std::sort(order.begin(), order.end(), [&](size_t a, size_t c) { return curv[a] > curv[c]; });
    int taken = 0;
    for (size_t k : order) {
      if (taken >= p.edges_per_sector || curv[k] <= p.edge_threshold) break;
      if (picked[k]) continue;
      f.edges.push_back(ring[k]);
      ++taken;
      for (size_t j = k - K; j <= k + K; ++j) picked[j] = 1;
    }
    for (size_t k = b; k < e; ++k)
      if (!picked[k] && curv[k] < p.plane_threshold) f.planes.push_back(ring[k]);
  }
}

// The features of rings [begin, end) of `by_ring` (point indices per ring), appended to f.
void ringFeatures(const std::vector<LidarPoint>& points, std::vector<std::vector<size_t>>& by_ring, size_t begin,
                  size_t end, const FeatureParams& p, Features& f) {
  // Buffers reused from ring to ring.
  std::vector<Eigen::Vector3f> ring;
  std::vector<float> range, steps, sorted;
  std::vector<double> curv;
  std::vector<char> picked;
  for (size_t r = begin; r < end; ++r) {
    auto& idx = by_ring[r];
    if (idx.size() < kMinRingPoints) continue;
    std::stable_sort(idx.begin(), idx.end(), [&](size_t a, size_t b) { return points[a].t < points[b].t; });
    const size_t n = idx.size();
    ring.resize(n);
    range.resize(n);
    for (size_t k = 0; k < n; ++k) {
      ring[k] = Eigen::Vector3f(points[idx[k]].x, points[idx[k]].y, points[idx[k]].z);
      range[k] = ring[k].norm();
    }
    curv.assign(n, 0);
    picked.assign(n, 0);
    for (size_t k = K; k + K < n; ++k) curv[k] = ringCurvature(ring, k);
    for (size_t k = 0; k < K && k < n; ++k) picked[k] = picked[n - 1 - k] = 1;
    markGaps(points, idx, steps, sorted, picked);
    markOcclusions(range, p, picked);
    selectInSectors(ring, curv, picked, p, f);
  }
}

}  // namespace

Features extractFeatures(const std::vector<LidarPoint>& points, int num_rings, const FeatureParams& p,
                         int threads) {
  int rings = num_rings;
  for (const auto& q : points) rings = std::max(rings, q.ring + 1);
  std::vector<std::vector<size_t>> by_ring(std::max(rings, 1));
  for (size_t i = 0; i < points.size(); ++i) {
    const auto& q = points[i];
    const float r = std::sqrt(q.x * q.x + q.y * q.y + q.z * q.z);
    if (q.ring < 0 || r < p.min_range_m || r > p.max_range_m) continue;
    by_ring[q.ring].push_back(i);
  }
  // Two halves of the rings side by side (or all on this thread); joined in ring order, the
  // same result on one or two threads.
  const size_t half = threads >= 2 && by_ring.size() >= 2 ? by_ring.size() / 2 : by_ring.size();
  Features f, upper;
  runSideBySide(
      threads, [&] { ringFeatures(points, by_ring, 0, half, p, f); },
      [&] { ringFeatures(points, by_ring, half, by_ring.size(), p, upper); });
  f.edges.insert(f.edges.end(), upper.edges.begin(), upper.edges.end());
  f.planes.insert(f.planes.end(), upper.planes.begin(), upper.planes.end());
  return f;
}

}  // namespace gcslam::odometry
