#include "gcslam/odometry/elevation.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include "gcslam/common/elevation.hpp"
#include "gcslam/common/key_flags.hpp"
#include "gcslam/odometry/flat_grid.hpp"
#include "gcslam/odometry/local_map.hpp"

namespace gcslam::odometry {

namespace {

constexpr double kDeg = M_PI / 180.0;
constexpr double kMinRangeM = 2.0;  ///< [m] nearer points are the vehicle or too coarse in angle
constexpr int kMinRingPoints = 20;  ///< ground points a ring needs to count in min_ground_rings

/// atan2(y, x) within 2e-5 rad (a minimax polynomial of atan on [0, 1] and the octant's
/// symmetries), for the azimuth bin of every scan point below the sensor: bins of 0.4 deg need no
/// more, and std::atan2 costs several times as much.
double azimuth(double x, double y) {
  const double ax = std::fabs(x), ay = std::fabs(y);
  const double hi = std::max(ax, ay), lo = std::min(ax, ay);
  if (hi == 0) return 0;
  const double z = lo / hi, z2 = z * z;
  double a = z * (0.99997726 +
                  z2 * (-0.33262347 + z2 * (0.19354346 + z2 * (-0.11643287 + z2 * (0.05265332 + z2 * -0.01172120)))));
  if (ay > ax) a = M_PI_2 - a;
  if (x < 0) a = M_PI - a;
  return y < 0 ? -a : a;
}

}  // namespace

ElevationParams ElevationParams::fromYaml(const config::Section& s) {
  using config::Range;
  ElevationParams p;
  s.get("enabled", p.enabled)
      .get("initial_deg", p.initial_deg, {-5, 5})
      .get("pair_min_m", p.pair_min_m, Range::positive(1000))
      .get("pair_target_m", p.pair_target_m, Range::positive(1000))
      .get("pair_max_m", p.pair_max_m, Range::positive(1000))
      .get("pair_every_m", p.pair_every_m, Range::positive(1000))
      .get("keep_keyframes", p.keep_keyframes, {2, 10000})
      .get("max_range_m", p.max_range_m, {kMinRangeM + 1, 1000})
      .get("ground_bin_deg", p.ground_bin_deg, {0.05, 10})
      .get("ground_max_slope_deg", p.ground_max_slope_deg, {0.1, 45})
      .get("ground_voxel_m", p.ground_voxel_m, {0.01, 10})
      .get("roughness_radius_m", p.roughness_radius_m, Range::positive(10))
      .get("max_roughness_m", p.max_roughness_m, {0, 1})
      .get("max_points", p.max_points, {100, 1000000})
      .get("match_radius_m", p.match_radius_m, Range::positive(10))
      .get("max_height_diff_m", p.max_height_diff_m, Range::positive(10))
      .get("huber_m", p.huber_m, Range::positive(10))
      .get("estimate_range_bias", p.estimate_range_bias)
      .get("range_bias_sigma_m", p.range_bias_sigma_m, Range::positive(10))
      .get("height_noise_m", p.height_noise_m, Range::positive(10))
      .get("per_ring", p.per_ring)
      .get("ring_sigma_deg", p.ring_sigma_deg, Range::positive(10))
      .get("iterations", p.iterations, {1, 100})
      .get("min_correspondences", p.min_correspondences, {10, 1000000})
      .get("min_ground_rings", p.min_ground_rings, {1, 1024})
      .get("max_pair_sigma_deg", p.max_pair_sigma_deg, Range::positive(10))
      .get("apply_sigma_deg", p.apply_sigma_deg, Range::positive(10))
      .get("min_pairs", p.min_pairs, {1, 100000})
      .get("reapply_deg", p.reapply_deg, Range::positive(10));
  s.checkNoUnknownKeys();
  if (!(p.pair_min_m <= p.pair_target_m && p.pair_target_m <= p.pair_max_m))
    throw config::ConfigError(s.path() + ": pair_min_m <= pair_target_m <= pair_max_m does not hold (" +
                              std::to_string(p.pair_min_m) + ", " + std::to_string(p.pair_target_m) + ", " +
                              std::to_string(p.pair_max_m) + ")");
  return p;
}

Eigen::Vector3d elevationDerivative(const Eigen::Vector3d& p) {
  const double h = std::hypot(p.x(), p.y());
  if (h < 1e-9) return Eigen::Vector3d::Zero();
  return {-p.z() * p.x() / h, -p.z() * p.y() / h, h};
}

ElevationCalibrator::ElevationCalibrator(const ElevationParams& p) : p_(p) {
  est_.sigma_rad = std::numeric_limits<double>::infinity();
  est_.applied_rad = p.initial_deg * kDeg;
}

namespace {

/// Rough ground (grass, gravel, low plants) is not seen at the same height from near and far:
/// a grazing beam stops on its top, a steep one goes deeper, which looks like an elevation
/// offset. Kept of `picked` (indices into `all`): spots whose neighbours in `all` (within
/// roughness_radius_m) fit a plane within max_roughness_m, and spots too sparse to tell (far
/// ones: the nearer view of the pair judges).
std::vector<size_t> smoothOnes(const std::vector<Eigen::Vector3f>& all, const std::vector<size_t>& picked,
                               const ElevationParams& p) {
  if (picked.empty()) return {};
  const float radius = static_cast<float>(p.roughness_radius_m);
  // A query reads five runs of five cells: fewer points than three of three. Kept on the thread
  // (FlatGrid::build).
  thread_local FlatGrid grid;
  grid.build(all, radius / 2);
  std::vector<Eigen::Vector3f> nb;
  std::vector<size_t> smooth;
  smooth.reserve(picked.size());
  for (const size_t i : picked) {
    const Eigen::Vector3f& v = all[i];
    if (grid.nearest(v.x(), v.y(), kMaxNeighbours, radius, &nb) >= 6) {
      // z - z0 = c0 + c1 (x - x0) + c2 (y - y0) by least squares; the rms of what is left, from
      // the sums in one pass (what is left is sum dz^2 - c . b at the solution; about the spot, in
      // metres, the sums lose nothing that matters at a centimetre).
      double sx = 0, sy = 0, sxx = 0, sxy = 0, syy = 0, sz = 0, sxz = 0, syz = 0, szz = 0;
      for (const auto& n : nb) {
        const double dx = double(n.x()) - v.x(), dy = double(n.y()) - v.y(), dz = double(n.z()) - v.z();
        sx += dx, sy += dy, sxx += dx * dx, sxy += dx * dy, syy += dy * dy;
        sz += dz, sxz += dx * dz, syz += dy * dz, szz += dz * dz;
      }
      // About the neighbours' mean the constant drops out: a 2 x 2 system in the slopes.
      const double n = static_cast<double>(nb.size());
      const double cxx = sxx - sx * sx / n, cxy = sxy - sx * sy / n, cyy = syy - sy * sy / n;
      const double cxz = sxz - sx * sz / n, cyz = syz - sy * sz / n, czz = szz - sz * sz / n;
      const double det = cxx * cyy - cxy * cxy;
      double ss = czz;
      if (det > 1e-9 * cxx * cyy) {
        ss -= ((cyy * cxz - cxy * cyz) * cxz + (cxx * cyz - cxy * cxz) * cyz) / det;
      } else if (cxx + cyy > 0) {
        // On a line (one ring's points): the slope along it only.
        const double l = cxx + cyy, ux = cxx >= cyy ? cxx : cxy, uy = cxx >= cyy ? cxy : cyy;
        const double un = std::hypot(ux, uy), pz = (ux * cxz + uy * cyz) / un;
        ss -= pz * pz / l;
      }
      ss = std::max(ss, 0.0);
      if (std::sqrt(ss / (nb.size() - 3)) > p.max_roughness_m) continue;
    }
    smooth.push_back(i);
  }
  return smooth;
}

/// Flags (1) the returns that are ground in `flags` (one per point); returns how many.
size_t groundFlags(const std::vector<LidarPoint>& points, int num_rings, const ElevationParams& p,
                   std::vector<uint8_t>* flags) {
  // The point of each (ring, azimuth bin), the first one met, with its horizontal range and
  // height (so that the walk up each bin below reads nothing else).
  const int bins = std::max(1, static_cast<int>(std::lround(360.0 / p.ground_bin_deg)));
  struct Cell {
    float h = 0, z = 0;  ///< [m] horizontal range, height
    int i = -1;          ///< the point's index, -1 none
  };
  thread_local std::vector<Cell> cell;  // kept on the thread, as groundPoints' buffers
  cell.assign(static_cast<size_t>(num_rings) * bins, Cell{});
  const double bins_per_rad = bins / (2 * M_PI);
  for (size_t i = 0; i < points.size(); ++i) {
    const auto& q = points[i];
    // Below the sensor only (the test below takes no other), within range.
    if (q.ring < 0 || q.ring >= num_rings || !(q.z < 0)) continue;
    const float r2 = q.x * q.x + q.y * q.y + q.z * q.z;
    if (!(r2 >= float(kMinRangeM * kMinRangeM) && r2 <= float(p.max_range_m * p.max_range_m))) continue;
    const double az = azimuth(q.x, q.y) + M_PI;  // [0, 2 pi]
    const int bin = std::clamp(static_cast<int>(az * bins_per_rad), 0, bins - 1);
    Cell& c = cell[static_cast<size_t>(q.ring) * bins + bin];
    if (c.i < 0) c = {std::sqrt(q.x * q.x + q.y * q.y), q.z, static_cast<int>(i)};
  }
  // Up each bin from the lowest ring: two consecutive returns whose rise over their horizontal
  // step is below the slope are both ground (level: the road, a car's roof; what matters is that
  // both keyframes see the same level surface, and the height gate of the matching drops the rest).
  const double max_slope = std::tan(p.ground_max_slope_deg * kDeg);
  std::vector<uint8_t>& ground = *flags;
  ground.assign(points.size(), 0);
  size_t flagged = 0;
  for (int bin = 0; bin < bins; ++bin) {
    const Cell* below = nullptr;
    for (int ring = 0; ring < num_rings; ++ring) {
      const Cell& c = cell[static_cast<size_t>(ring) * bins + bin];
      if (c.i < 0) continue;
      // Both below the sensor (a ceiling or a canopy is not what the offset lowers): every cell's is.
      if (below) {
        const double dh = double(c.h) - double(below->h);
        const double dz = double(c.z) - double(below->z);
        if (dh > 0.02 && std::fabs(dz) <= max_slope * dh) {
          flagged += !ground[below->i] + !ground[c.i];
          ground[below->i] = ground[c.i] = 1;
        }
      }
      below = &c;
    }
  }
  return flagged;
}

/// H += w J J^T (the upper triangle only: mirrored once the points are summed) and g += w J r,
/// for a pair's normal equations. Unrolled: as loops they cost a tenth of a pair's time.
inline void accumulateUpper(const double (&J)[5], double w, double r, Eigen::Matrix<double, 5, 5>* H,
                            Eigen::Matrix<double, 5, 1>* g) {
#pragma GCC unroll 5
  for (int ia = 0; ia < 5; ++ia) {
    const double wa = w * J[ia];
    (*g)(ia) += wa * r;
#pragma GCC unroll 5
    for (int ib = ia; ib < 5; ++ib) (*H)(ia, ib) += wa * J[ib];
  }
}

/// What a pair's residual needs of each point and does not change over the iterations: of the
/// older keyframe's, its height and the heights of its elevation derivative and of its beam's
/// direction (in its own frame); of the newer one's, the point, the derivative and the direction
/// (in its frame, turned by the pose each iteration). Kept on the thread between pairs, as the grid.
struct PairTerms {
  struct Older {
    double z, gz, uz;
  };
  struct Newer {
    Eigen::Vector3d q, g, u;
  };
  std::vector<Older> a;
  std::vector<Newer> b;
  void set(const std::vector<Eigen::Vector3f>& older, const std::vector<Eigen::Vector3f>& newer) {
    a.resize(older.size());
    for (size_t j = 0; j < older.size(); ++j) {
      const Eigen::Vector3d c = older[j].cast<double>();
      a[j] = {c.z(), elevationDerivative(c).z(), c.normalized().z()};
    }
    b.resize(newer.size());
    for (size_t i = 0; i < newer.size(); ++i) {
      const Eigen::Vector3d q = newer[i].cast<double>();
      b[i] = {q, elevationDerivative(q), q.normalized()};
    }
  }
};

}  // namespace

std::vector<Eigen::Vector3f> groundPoints(const std::vector<LidarPoint>& points, int num_rings,
                                          const ElevationParams& p, std::vector<int16_t>* rings) {
  std::vector<Eigen::Vector3f> chosen;
  std::vector<int16_t> chosen_rings;
  if (rings) rings->clear();
  if (num_rings < 2) return chosen;
  // Kept on the thread between scans (with the cells in groundFlags: about 1.5 MB on a 64-ring
  // head, which a fresh allocation pays for in page faults each time).
  thread_local std::vector<uint8_t> ground;
  thread_local KeyFlags seen;  // voxel keys (std::unordered_set allocates a node for each)
  thread_local std::vector<Eigen::Vector3f> out;  // one per voxel, before the thinning
  thread_local std::vector<int16_t> ring_of;
  out.clear(), ring_of.clear();
  const size_t flagged = groundFlags(points, num_rings, p, &ground);
  // One point per voxel, the first one met.
  seen.clear(flagged);
  const double inv = 1.0 / p.ground_voxel_m;
  const auto key = [&](float c) {
    return static_cast<uint64_t>(static_cast<int64_t>(std::floor(c * inv)) + (1 << 20)) & 0x1fffffu;
  };
  for (size_t i = 0; i < points.size(); ++i) {
    if (!ground[i]) continue;
    const Eigen::Vector3f v(points[i].x, points[i].y, points[i].z);
    if (seen.set(key(v.x()) | key(v.y()) << 21 | key(v.z()) << 42, 1) == 0) {
      out.push_back(v);
      ring_of.push_back(points[i].ring);
    }
  }
  // At most max_points, evenly thinned, then the rough ones dropped (judged among all of them).
  std::vector<size_t> picked;
  const size_t keep = std::min(out.size(), static_cast<size_t>(p.max_points));
  const double step = keep > 0 ? double(out.size()) / keep : 1.0;
  for (size_t k = 0; k < keep; ++k) picked.push_back(static_cast<size_t>(k * step));
  if (p.max_roughness_m > 0) picked = smoothOnes(out, picked, p);
  chosen.reserve(picked.size());
  chosen_rings.reserve(picked.size());
  for (const size_t i : picked) chosen.push_back(out[i]), chosen_rings.push_back(ring_of[i]);
  if (rings) *rings = std::move(chosen_rings);
  return chosen;
}

ElevationPair ElevationCalibrator::solvePair(const std::vector<Eigen::Vector3f>& a,
                                             const std::vector<Eigen::Vector3f>& b, const Eigen::Isometry3d& T_a_b,
                                             double applied_rad, Eigen::Isometry3d* fitted) const {
  ElevationPair out;
  out.baseline_m = T_a_b.translation().norm();
  out.delta_rad = applied_rad;
  out.sigma_rad = std::numeric_limits<double>::infinity();
  if (a.size() < 10 || b.size() < 10) return out;
  // a's ground points by their horizontal position; what the residual needs of both sides'
  // points, once (PairTerms).
  const float radius = static_cast<float>(p_.match_radius_m);
  thread_local FlatGrid grid;  // kept on the thread (FlatGrid::build)
  grid.build(a, radius);
  thread_local PairTerms terms;
  terms.set(a, b);
  // The unknowns: [rx, ry, tz] of a left perturbation of T_a_b, and delta (beyond applied_rad).
  Eigen::Matrix3d R = T_a_b.linear();
  Eigen::Vector3d t = T_a_b.translation();
  double delta = 0, range_bias = 0;
  using Mat5 = Eigen::Matrix<double, 5, 5>;
  using Vec5 = Eigen::Matrix<double, 5, 1>;
  Mat5 H = Mat5::Zero();
  int used = 0;
  double sum_w_r2 = 0, sum_w = 0;
  const bool with_range = p_.estimate_range_bias;
  // Heights are along a's up: level ground is level in it within its tilt.
  for (int it = 0; it < p_.iterations; ++it) {
    H.setZero();
    Vec5 g = Vec5::Zero();
    used = 0, sum_w_r2 = 0, sum_w = 0;
    for (const auto& [q, g0, u0] : terms.b) {
      const Eigen::Vector3d gq = R * g0;
      const Eigen::Vector3d uq = R * u0;
      const Eigen::Vector3d x0 = R * q + t;
      const Eigen::Vector3d x = x0 + delta * gq + range_bias * uq;  // where the point truly is, in a's frame
      const int j = grid.nearest(float(x.x()), float(x.y()), radius);
      if (j < 0) continue;
      const auto& c = terms.a[j];
      const double r = x.z() - c.z - delta * c.gz - range_bias * c.uz;
      if (std::fabs(r) > p_.max_height_diff_m) continue;
      const double w = std::fabs(r) <= p_.huber_m ? 1.0 : p_.huber_m / std::fabs(r);
      // d r / d [rx, ry] is x0 x up.
      const double J[5] = {x0.y(), -x0.x(), 1.0, gq.z() - c.gz, with_range ? uq.z() - c.uz : 0.0};
      accumulateUpper(J, w, r, &H, &g);
      sum_w_r2 += w * r * r;
      sum_w += w;
      ++used;
    }
    H.triangularView<Eigen::StrictlyLower>() = H.transpose();
    if (used < p_.min_correspondences) break;
    // In units of the height noise: the range offset's prior (a calibrated sensor's range is
    // within a few centimetres: with sparse ground, a VLP-16's, it would trade freely against delta).
    const double s2z = p_.height_noise_m * p_.height_noise_m;
    H(4, 4) += with_range ? s2z / (p_.range_bias_sigma_m * p_.range_bias_sigma_m) : 1.0;
    g(4) += with_range ? s2z / (p_.range_bias_sigma_m * p_.range_bias_sigma_m) * range_bias : 0.0;
    const Vec5 dx = -H.ldlt().solve(g);
    if (!dx.allFinite()) break;
    const Eigen::Vector3d w(dx(0), dx(1), 0);
    const Eigen::Matrix3d dR =
        w.norm() > 0 ? Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix() : Eigen::Matrix3d::Identity();
    R = dR * R;
    t = dR * t + Eigen::Vector3d(0, 0, dx(2));
    delta += dx(3);
    range_bias += dx(4);
    if (w.norm() < 1e-6 && std::fabs(dx(2)) < 1e-4 && std::fabs(dx(3)) < 1e-6) break;  // 0.00006 deg, 0.1 mm
  }
  out.correspondences = used;
  if (used < p_.min_correspondences) return out;
  const double s2 = sum_w_r2 / std::max(1.0, sum_w - 5) * (sum_w / used);
  const Mat5 cov = H.inverse() * s2;
  out.rms_m = std::sqrt(sum_w_r2 / sum_w);
  out.delta_rad = applied_rad + delta;
  out.sigma_rad = cov(3, 3) > 0 ? std::sqrt(cov(3, 3)) : std::numeric_limits<double>::infinity();
  out.range_bias_m = range_bias;
  if (fitted) fitted->matrix() << R, t, Eigen::RowVector3d::Zero(), 1;
  return out;
}

RingSystem::RingSystem(int rings)
    : H(Eigen::MatrixXd::Zero(rings, rings)),
      rhs(Eigen::VectorXd::Zero(rings)),
      weight(Eigen::VectorXd::Zero(rings)),
      weight_range(Eigen::VectorXd::Zero(rings)) {}

RingSystem& RingSystem::operator+=(const RingSystem& o) {
  H += o.H, rhs += o.rhs, weight += o.weight, weight_range += o.weight_range, pairs += o.pairs;
  return *this;
}

RingSystem& RingSystem::operator-=(const RingSystem& o) {
  H -= o.H, rhs -= o.rhs, weight -= o.weight, weight_range -= o.weight_range, pairs -= o.pairs;
  return *this;
}

namespace {
/// A ring counts as seen (reported, and in the rms) with this much matched ground (weights).
constexpr double kMinRingWeight = 200;
}  // namespace

RingSolution solveRings(const RingSystem& s, const ElevationParams& p) {
  RingSolution out;
  const int nr = s.rings();
  if (nr < 1 || s.pairs <= 0) return out;
  // The mode pairs cannot see: ring k raised by c / h_k, h_k the mean horizontal range of its
  // ground, lifts all of every keyframe's ground by c alike (a sensor mounted c higher). It is
  // taken out of the data (the data's cost minimised along it, a Schur complement) and left to
  // the prior, which puts it where the rings scatter least about their mean.
  Eigen::VectorXd v = Eigen::VectorXd::Zero(nr);
  out.seen.assign(nr, false);
  for (int k = 0; k < nr; ++k) {
    if (s.weight(k) > 0 && s.weight_range(k) > 0) v(k) = s.weight(k) / s.weight_range(k);
    out.seen[k] = s.weight(k) >= kMinRingWeight;
  }
  Eigen::MatrixXd A = s.H;
  Eigen::VectorXd b = s.rhs;
  const Eigen::VectorXd Hv = A * v;
  const double vHv = v.dot(Hv);
  if (vHv > 0) {
    A -= Hv * Hv.transpose() / vHv;
    b -= Hv * (v.dot(b) / vHv);
  }
  // The prior in the data's units (its height noise): the rings about their mean.
  const double s2z = p.height_noise_m * p.height_noise_m, ring_sigma = p.ring_sigma_deg * kDeg;
  A += s2z / (ring_sigma * ring_sigma) *
       (Eigen::MatrixXd::Identity(nr, nr) - Eigen::MatrixXd::Constant(nr, nr, 1.0 / nr));
  const Eigen::VectorXd x = A.ldlt().solve(b);
  if (!x.allFinite()) return out;
  out.ring_rad.assign(x.data(), x.data() + nr);
  out.mean_rad = x.mean();
  out.ok = true;
  return out;
}

void ElevationCalibrator::addRingEquations(const std::vector<Eigen::Vector3f>& a, const std::vector<int16_t>& a_rings,
                                           const std::vector<Eigen::Vector3f>& b, const std::vector<int16_t>& b_rings,
                                           const Eigen::Isometry3d& fitted, const ElevationPair& pr, double applied_rad,
                                           RingSystem* out) const {
  const int nr = out->rings();
  if (nr < 1 || a.size() < 10 || a.size() != a_rings.size() || b.size() != b_rings.size()) return;
  const float radius = static_cast<float>(p_.match_radius_m);
  thread_local FlatGrid grid;  // kept on the thread (FlatGrid::build)
  grid.build(a, radius);
  // The residual of solvePair with one offset per ring, linear about the points as stored
  // (applied_rad in them) at the pose the common fit ended at; matched as it ended. Unknowns:
  // [rx, ry, tz] of the pose, then the rings'. No range offset: per ring it is a height shift of
  // that ring's ground, which the ring's own offset takes (fitted together, the two trade along
  // a smooth pattern of the rings that the priors cannot tell apart: 0.09 deg on the urban).
  const Eigen::Matrix3d R = fitted.linear();
  const Eigen::Vector3d t = fitted.translation(), up = Eigen::Vector3d::UnitZ();
  const double delta = pr.delta_rad - applied_rad, rb = pr.range_bias_m;
  Eigen::MatrixXd Hp = Eigen::MatrixXd::Zero(3 + nr, 3 + nr);
  Eigen::VectorXd gp = Eigen::VectorXd::Zero(3 + nr);
  RingSystem one(nr);
  for (size_t i = 0; i < b.size(); ++i) {
    const Eigen::Vector3d q = b[i].cast<double>();
    const Eigen::Vector3d gq = R * elevationDerivative(q), uq = R * q.normalized(), x0 = R * q + t;
    const Eigen::Vector3d x = x0 + delta * gq + rb * uq;
    const int j = grid.nearest(float(x.x()), float(x.y()), radius);
    if (j < 0) continue;
    const int kq = b_rings[i], kc = a_rings[j];
    if (kq < 0 || kq >= nr || kc < 0 || kc >= nr) continue;
    const Eigen::Vector3d c = a[j].cast<double>();
    const Eigen::Vector3d gc = elevationDerivative(c), uc = c.normalized();
    const double r = up.dot(x - c - delta * gc - rb * uc);
    if (std::fabs(r) > p_.max_height_diff_m) continue;
    const double w = std::fabs(r) <= p_.huber_m ? 1.0 : p_.huber_m / std::fabs(r);
    const Eigen::Vector3d dr_dw = x0.cross(up);
    const std::array<std::pair<int, double>, 5> J = {
        {{0, dr_dw.x()}, {1, dr_dw.y()}, {2, 1.0}, {3 + kq, up.dot(gq)}, {3 + kc, -up.dot(gc)}}};
    const double r0 = up.dot(x0 - c);
    for (const auto& [ia, va] : J) {
      gp(ia) += w * va * r0;
      for (const auto& [ib, vb] : J) Hp(ia, ib) += w * va * vb;
    }
    one.weight(kq) += w, one.weight_range(kq) += w * up.dot(gq);
    one.weight(kc) += w, one.weight_range(kc) += w * up.dot(gc);
  }
  // The pose marginalised (Schur); H x = H a - g in absolute offsets, a the correction the points hold.
  const Eigen::Matrix3d Hll_inv = Hp.topLeftCorner<3, 3>().inverse();
  if (!Hll_inv.allFinite()) return;
  const Eigen::MatrixXd Hgl = Hp.bottomLeftCorner(nr, 3);
  one.H = Hp.bottomRightCorner(nr, nr) - Hgl * Hll_inv * Hgl.transpose();
  one.rhs = one.H * Eigen::VectorXd::Constant(nr, applied_rad) - (gp.tail(nr) - Hgl * Hll_inv * gp.head<3>());
  one.pairs = 1;
  *out += one;
}

std::optional<ElevationPair> ElevationCalibrator::addKeyframe(int64_t id, const Eigen::Isometry3d& T_odom_lidar,
                                                              const std::vector<LidarPoint>& points, int num_rings) {
  Stored s{id, T_odom_lidar, {}, {}};
  std::optional<ElevationPair> made;
  // Ground is taken once per pair_every_m of travel, and that keyframe paired with the one of
  // them whose distance is nearest pair_target_m, within the bounds (a pair per keyframe would
  // count the same ground many times over, and the ground of every keyframe cost as much as
  // the pairs). Every keyframe's pose is kept: the local map's frames are corrected about them.
  if (!sampled_ || (T_odom_lidar.translation() - last_pair_at_).norm() >= p_.pair_every_m) {
    s.ground = groundPoints(points, num_rings, p_, &s.rings);
    std::vector<int> per_ring(std::max(num_rings, 0), 0);
    for (const int16_t k : s.rings) s.rings_seen += ++per_ring[k] == kMinRingPoints;
    if (p_.per_ring && groups_.empty() && num_rings > 1) groups_.assign(kJackknifeGroups, RingSystem(num_rings));
    const Stored* partner = nullptr;
    double best = std::numeric_limits<double>::infinity();
    for (const auto& k : kept_) {
      const double d = (k.T_odom_lidar.translation() - T_odom_lidar.translation()).norm();
      if (k.ground.empty() || d < p_.pair_min_m || d > p_.pair_max_m) continue;
      if (std::fabs(d - p_.pair_target_m) < best) best = std::fabs(d - p_.pair_target_m), partner = &k;
    }
    if (partner) made = makePair(*partner, s, num_rings);
    last_pair_at_ = T_odom_lidar.translation();
    sampled_ = true;
  }
  kept_.push_back(std::move(s));
  while (kept_.size() > static_cast<size_t>(p_.keep_keyframes)) kept_.pop_front();
  return made;
}

ElevationPair ElevationCalibrator::makePair(const Stored& partner, const Stored& s, int num_rings) {
  Eigen::Isometry3d fitted;
  ElevationPair pr =
      solvePair(partner.ground, s.ground, partner.T_odom_lidar.inverse() * s.T_odom_lidar, est_.applied_rad, &fitted);
  pr.from_id = partner.id;
  pr.to_id = s.id;
  pr.used = std::isfinite(pr.sigma_rad) && pr.sigma_rad <= p_.max_pair_sigma_deg * kDeg &&
            std::min(partner.rings_seen, s.rings_seen) >= p_.min_ground_rings;
  pairs_.push_back(pr);
  updatePairs();
  if (!groups_.empty() && groups_.front().rings() == num_rings) {
    // The pairs' own estimates still screen out a pair on moving objects or a failed
    // registration (beyond 4 of their standard deviations); the rings' system cannot.
    const bool inlier = pair_inliers_ < 4 || std::fabs(pr.delta_rad - est_.pair_mean_rad) <= 4 * est_.pair_scatter_rad;
    if (pr.used && inlier) {
      addRingEquations(partner.ground, partner.rings, s.ground, s.rings, fitted, pr, est_.applied_rad,
                       &groups_[(ring_pairs_ / kJackknifeRun) % kJackknifeGroups]);
      ++ring_pairs_;
    }
    updateRings();
  }
  return pr;
}

void ElevationCalibrator::updatePairs() {
  // Weighted mean of the counted pairs, then again without those beyond 4 scatter-sigmas of it
  // (a pair on moving objects or a failed registration).
  std::vector<const ElevationPair*> in;
  for (const auto& pr : pairs_)
    if (pr.used) in.push_back(&pr);
  const auto fit = [](const std::vector<const ElevationPair*>& v, double* mean, double* sigma) {
    double sw = 0, swx = 0;
    for (const auto* pr : v) {
      const double w = 1 / (pr->sigma_rad * pr->sigma_rad);
      sw += w, swx += w * pr->delta_rad;
    }
    *mean = swx / sw;
    double swd = 0;
    for (const auto* pr : v) swd += (pr->delta_rad - *mean) * (pr->delta_rad - *mean) / (pr->sigma_rad * pr->sigma_rad);
    const double formal = std::sqrt(1 / sw);
    // The scatter's sigma of the mean (pairs share ground, so the formal one is optimistic).
    const double scatter =
        v.size() > 1 ? std::sqrt(swd / sw / (v.size() - 1)) : std::numeric_limits<double>::infinity();
    *sigma = std::max(formal, scatter);
  };
  if (in.empty()) return;
  double mean = 0, sigma = 0;
  fit(in, &mean, &sigma);
  if (in.size() >= 4) {
    const double spread = sigma * std::sqrt(double(in.size()));
    std::vector<const ElevationPair*> kept;
    for (const auto* pr : in)
      if (std::fabs(pr->delta_rad - mean) <= 4 * spread) kept.push_back(pr);
    if (kept.size() >= 2 && kept.size() < in.size()) fit(kept, &mean, &sigma), in.swap(kept);
  }
  est_.pair_mean_rad = mean;
  est_.pair_scatter_rad = sigma * std::sqrt(double(in.size()));
  pair_inliers_ = static_cast<int>(in.size());
  double sw = 0, swb = 0;
  for (const auto* pr : in) {
    const double w = 1 / (pr->sigma_rad * pr->sigma_rad);
    sw += w, swb += w * pr->range_bias_m;
  }
  est_.range_bias_m = swb / sw;
  if (p_.per_ring) return;  // the estimate is updateRings'
  est_.delta_rad = mean;
  est_.sigma_rad = sigma;
  est_.pairs = static_cast<int>(in.size());
}

void ElevationCalibrator::updateRings() {
  RingSystem total(groups_.front().rings());
  for (const auto& g : groups_) total += g;
  const RingSolution all = solveRings(total, p_);
  if (!all.ok) return;
  // The delete-a-group jackknife: the mean again without each group of pairs in turn.
  std::vector<double> means;
  for (const auto& g : groups_) {
    if (g.pairs == 0) continue;
    RingSystem without = total;
    without -= g;
    const RingSolution s = solveRings(without, p_);
    if (s.ok) means.push_back(s.mean_rad);
  }
  double sigma = std::numeric_limits<double>::infinity();
  if (means.size() >= 5) {
    const double m = static_cast<double>(means.size());
    double mean = 0, ss = 0;
    for (double v : means) mean += v / m;
    for (double v : means) ss += (v - mean) * (v - mean);
    sigma = std::sqrt((m - 1) / m * ss);
  }
  est_.delta_rad = all.mean_rad;
  est_.sigma_rad = sigma;
  est_.pairs = total.pairs;
  est_.ring_rad.assign(all.ring_rad.size(), std::numeric_limits<double>::quiet_NaN());
  double seen = 0, sum = 0, ss = 0;
  for (size_t k = 0; k < all.ring_rad.size(); ++k)
    if (all.seen[k]) est_.ring_rad[k] = all.ring_rad[k], sum += all.ring_rad[k], ++seen;
  for (size_t k = 0; k < all.ring_rad.size(); ++k)
    if (all.seen[k]) ss += (all.ring_rad[k] - sum / seen) * (all.ring_rad[k] - sum / seen);
  est_.ring_rms_rad = seen > 0 ? std::sqrt(ss / seen) : 0;
}

bool ElevationCalibrator::shouldApply(int64_t utime, double* change_rad) {
  if (!p_.enabled || est_.pairs < p_.min_pairs || !(est_.sigma_rad <= p_.apply_sigma_deg * kDeg)) return false;
  const double change = est_.delta_rad - est_.applied_rad;
  if (est_.applications > 0 && std::fabs(change) < p_.reapply_deg * kDeg) return false;
  if (est_.applications == 0 && std::fabs(change) < 1e-9) return false;
  for (auto& k : kept_) raiseElevation(k.ground, change);
  est_.applied_rad = est_.delta_rad;
  est_.applied_utime = utime;
  ++est_.applications;
  *change_rad = change;
  return true;
}

std::optional<Eigen::Isometry3d> ElevationCalibrator::poseOf(int64_t id) const {
  for (const auto& k : kept_)
    if (k.id == id) return k.T_odom_lidar;
  return std::nullopt;
}

void ElevationCalibrator::save(ByteWriter& w) const {
  w.put<double>(est_.delta_rad);
  w.put<double>(est_.sigma_rad);
  w.put<double>(est_.range_bias_m);
  w.put<int32_t>(est_.pairs);
  w.put<double>(est_.applied_rad);
  w.put<int64_t>(est_.applied_utime);
  w.put<int32_t>(est_.applications);
  w.put<uint64_t>(pairs_.size());
  for (const auto& pr : pairs_) {
    w.put<int64_t>(pr.from_id);
    w.put<int64_t>(pr.to_id);
    w.put<double>(pr.baseline_m);
    w.put<double>(pr.delta_rad);
    w.put<double>(pr.sigma_rad);
    w.put<int32_t>(pr.correspondences);
    w.put<double>(pr.rms_m);
    w.put<double>(pr.range_bias_m);
    w.put<uint8_t>(pr.used ? 1 : 0);
  }
  for (int k = 0; k < 3; ++k) w.put<double>(last_pair_at_(k));
  // The rings' groups (per_ring): their count, the rings, the pairs in them; each group's pairs,
  // H (row-major), rhs, weights and weighted ranges.
  w.put<int32_t>(static_cast<int32_t>(groups_.size()));
  w.put<int32_t>(groups_.empty() ? 0 : groups_.front().rings());
  w.put<int32_t>(ring_pairs_);
  for (const auto& g : groups_) {
    w.put<int32_t>(g.pairs);
    for (int i = 0; i < g.H.rows(); ++i)
      for (int j = 0; j < g.H.cols(); ++j) w.put<double>(g.H(i, j));
    for (int i = 0; i < g.rhs.size(); ++i) w.put<double>(g.rhs(i));
    for (int i = 0; i < g.rings(); ++i) w.put<double>(g.weight(i)), w.put<double>(g.weight_range(i));
  }
}

void ElevationCalibrator::restore(ByteReader& r) {
  est_.delta_rad = r.get<double>("elevation.delta");
  est_.sigma_rad = r.get<double>("elevation.sigma");
  est_.range_bias_m = r.get<double>("elevation.range_bias");
  est_.pairs = r.get<int32_t>("elevation.pairs");
  est_.applied_rad = r.get<double>("elevation.applied");
  est_.applied_utime = r.get<int64_t>("elevation.applied_utime");
  est_.applications = r.get<int32_t>("elevation.applications");
  const uint64_t n = r.get<uint64_t>("elevation.pair count");
  if (n > r.remaining() / 57) r.fail("elevation.pair count " + std::to_string(n) + " is more than the bytes left hold");
  pairs_.clear();
  for (uint64_t i = 0; i < n; ++i) {
    ElevationPair pr;
    pr.from_id = r.get<int64_t>("elevation.pair.from");
    pr.to_id = r.get<int64_t>("elevation.pair.to");
    pr.baseline_m = r.get<double>("elevation.pair.baseline");
    pr.delta_rad = r.get<double>("elevation.pair.delta");
    pr.sigma_rad = r.get<double>("elevation.pair.sigma");
    pr.correspondences = r.get<int32_t>("elevation.pair.correspondences");
    pr.rms_m = r.get<double>("elevation.pair.rms");
    pr.range_bias_m = r.get<double>("elevation.pair.range_bias");
    pr.used = r.get<uint8_t>("elevation.pair.used") != 0;
    pairs_.push_back(pr);
  }
  for (int k = 0; k < 3; ++k) last_pair_at_(k) = r.get<double>("elevation.last_pair_at");
  const int32_t groups = r.get<int32_t>("elevation.ring groups"), rings = r.get<int32_t>("elevation.rings");
  ring_pairs_ = r.get<int32_t>("elevation.ring pairs");
  if (groups < 0 || groups > kJackknifeGroups || rings < 0 || rings > 1024 || ring_pairs_ < 0)
    r.fail("elevation: " + std::to_string(groups) + " ring groups of " + std::to_string(rings) + " rings, " +
           std::to_string(ring_pairs_) + " pairs is not a calibrator's");
  const uint64_t group_bytes = 4 + 8 * (uint64_t(rings) * rings + 3 * uint64_t(rings));
  if (uint64_t(groups) * group_bytes > r.remaining())
    r.fail("elevation: " + std::to_string(groups) + " ring groups are more than the bytes left hold");
  groups_.assign(groups, RingSystem(rings));
  for (auto& g : groups_) {
    g.pairs = r.get<int32_t>("elevation.group pairs");
    for (int i = 0; i < g.H.rows(); ++i)
      for (int j = 0; j < g.H.cols(); ++j) g.H(i, j) = r.get<double>("elevation.group H");
    for (int i = 0; i < g.rhs.size(); ++i) g.rhs(i) = r.get<double>("elevation.group rhs");
    for (int i = 0; i < rings; ++i)
      g.weight(i) = r.get<double>("elevation.group weight"), g.weight_range(i) = r.get<double>("elevation.group range");
  }
  if (!pairs_.empty()) updatePairs();
  if (!groups_.empty() && ring_pairs_ > 0) updateRings();
  sampled_ = false;
  kept_.clear();  // the kept keyframes are not checkpointed: pairing starts again after a restart
}

}  // namespace gcslam::odometry
