#pragma once
// Self-calibration of the LiDAR's common elevation-angle offset (issue 30; the derivation is in
// modules/odometry/README.md, "Elevation self-calibration").
//
// A spinning LiDAR whose beams all sit `delta` too low in elevation measures a point at range r
// and elevation e at r (cos(e) u, sin(e)) instead of r (cos(e + delta) u, sin(e + delta)), u the
// horizontal unit direction: to first order it is displaced by -delta g(p) with
//   g(p) = d p / d e = (-z x / h, -z y / h, h),  h = sqrt(x^2 + y^2),
// mostly vertical and as large as the horizontal range. Level ground seen from two places is
// lowered by delta times each view's horizontal range: where a keyframe sees a spot of ground at
// 20 m and a later one, 12 m on, at 8 m, the two heights of that spot disagree by 12 m x delta
// (0.042 m at 0.2 deg). A relative height, roll or pitch error of the two poses shifts the heights
// by a constant or by something growing with the distance along x or y; the range difference
// does neither (it is about constant, +-baseline, ahead of and behind both), so each pair of
// keyframes some metres apart measures delta: the ground points of the newer one are matched to
// the older one's within a few decimetres horizontally, and their height differences are fitted
// over delta, the relative height, roll and pitch together (x, y and yaw, which level ground does
// not see, stay the odometry's). The estimate is the weighted mean of the pairs' measurements,
// its sigma the larger of their formal sigma and their scatter (pairs overlap, so the formal one
// alone is optimistic).
#include <Eigen/Geometry>
#include <deque>
#include <optional>
#include <vector>

#include "gcslam/common/binary.hpp"
#include "gcslam/common/config.hpp"
#include "gcslam/common/types.hpp"

namespace gcslam::odometry {

struct ElevationParams {
  bool enabled = false;    ///< estimate the offset (and apply it once confident)
  double initial_deg = 0;  ///< [deg] applied from the first scan (a previous run's estimate)
  /// [m] a keyframe is paired with the stored one nearest `pair_target_m` behind it, within
  /// [pair_min_m, pair_max_m]: the signal is delta times the range difference, so a longer
  /// baseline gives more of it, and less overlap.
  double pair_min_m = 6, pair_target_m = 12, pair_max_m = 25;
  /// [m] of travel between two keyframes whose ground is taken and paired: a pair per keyframe
  /// would count the same ground many times over (and cost a ground extraction and a fit each).
  double pair_every_m = 3;
  int keep_keyframes = 60;  ///< keyframes kept for pairing (the newest)
  double max_range_m = 60;  ///< [m] points beyond are not used
  /// Ground: a point whose next ring up in the same azimuth bin rises by less than this slope
  /// (both points are ground), as LeGO-LOAM segments it; the LiDAR is taken to be mounted level.
  double ground_bin_deg = 0.4, ground_max_slope_deg = 8;
  double ground_voxel_m = 0.2;  ///< [m] one ground point per voxel
  /// [m] ground rougher than this (plane-fit rms of the neighbours within roughness_radius_m) is
  /// not used: grass and gravel are seen higher from afar than from near. 0: no test.
  double roughness_radius_m = 0.6, max_roughness_m = 0.02;
  int max_points = 6000;           ///< ground points per keyframe, after the voxel grid (evenly thinned)
  double match_radius_m = 0.3;     ///< [m] horizontal distance of a matched pair of ground points
  double max_height_diff_m = 0.3;  ///< [m] a matched pair further apart in height is not ground in both
  double huber_m = 0.05;           ///< [m] height differences beyond are down-weighted
  /// Fit a common range offset of the sensor with the pair (a nuisance, reported, not applied): a
  /// point moved by dr along its beam rises by dr z / r, which also differs between a near and a
  /// far view. KITTI's HDL-64E shows one of about -4 cm; left out, it pulls the offset estimate
  /// down by 0.08 deg there (modules/odometry/README.md).
  bool estimate_range_bias = true;
  /// [m] prior sigma of that range offset (datasheets: 2-3 cm accuracy), against a height noise of
  /// height_noise_m per matched pair of ground points.
  double range_bias_sigma_m = 0.05, height_noise_m = 0.03;
  /// Estimate one offset per ring (and report the common one as their mean): a multi-laser head's
  /// lasers are calibrated one by one, and a per-laser error is not a common offset (the pairs
  /// see it through the few rings whose ground they match, each differently). The derivation,
  /// and why a common height shift of the ground is fixed by the prior: "Per-ring offsets" in
  /// modules/odometry/README.md. Off by default: per ring, a range offset is the same height
  /// shift, and KITTI's (about -4 cm) takes the rings' mean to -0.09 deg for 0.205.
  bool per_ring = false;
  /// [deg] prior scatter of the rings' offsets about their mean (what a factory calibration
  /// leaves: KITTI's per-laser table is given to 0.01 deg, our simulator draws 0.05 by default).
  double ring_sigma_deg = 0.1;
  int iterations = 10;
  int min_correspondences = 200;
  /// A keyframe whose ground spans fewer rings (with kMinRingPoints points each) makes no pair
  /// that counts: the offset is read from the ground's spread in range, and a 16-ring head meets
  /// level ground on at most seven rings within 60 m; on the simulated park its pairs, even from
  /// the true poses, scatter by ten times their formal sigma (up to 1 deg). A 64-ring head's
  /// ground spans about 50 (KITTI, the simulated urban), a 32-ring one's about 20.
  int min_ground_rings = 12;
  double max_pair_sigma_deg = 0.05;  ///< [deg] a pair that says less is not counted
  /// [deg] the estimate is applied once its sigma is below this and `min_pairs` pairs agree.
  /// 0.02 deg is 10 mm at 30 m, under the range noise of every sensor we model (2-3 cm), and a
  /// tenth of KITTI's offset: applied then, the error left is a tenth of the one removed, and the
  /// estimate goes on converging (reapply_deg). A tighter bound waits longer: on KITTI's 173 m
  /// the scatter of the pairs (0.06 deg) reaches 0.01 deg only at the end.
  double apply_sigma_deg = 0.02;
  int min_pairs = 8;
  /// [deg] once applied, re-applied when the estimate has moved this far from the applied value.
  double reapply_deg = 0.01;

  static ElevationParams fromYaml(const config::Section& s);
};

/// The ground points of a de-skewed scan (LiDAR frame; rings needed: none without them), one per
/// ground_voxel_m voxel, at most max_points.
std::vector<Eigen::Vector3f> groundPoints(const std::vector<LidarPoint>& points, int num_rings,
                                          const ElevationParams& p, std::vector<int16_t>* rings = nullptr);

/// The normal equations of every ring's offset, summed over pairs, each pair's roll, pitch and
/// height marginalised: H x = rhs in absolute offsets [rad], in units of the height noise
/// (Huber-weighted correspondences of weight 1).
struct RingSystem {
  Eigen::MatrixXd H;
  Eigen::VectorXd rhs;
  /// Per ring: the sum of the weights and of weight x horizontal range of its matched ground
  /// points (the mean range fixes the unobservable height-shift mode, 1 / range).
  Eigen::VectorXd weight, weight_range;
  int pairs = 0;
  explicit RingSystem(int rings = 0);
  int rings() const { return static_cast<int>(weight.size()); }
  RingSystem& operator+=(const RingSystem& o);
  RingSystem& operator-=(const RingSystem& o);
};

/// The rings' offsets from a RingSystem: the height-shift mode removed from the data, the rings
/// tied to their (free) mean by ring_sigma_deg.
struct RingSolution {
  std::vector<double> ring_rad;  ///< every ring's (those without data at the mean)
  std::vector<bool> seen;        ///< rings with matched ground
  double mean_rad = 0;           ///< over every ring (= over the seen ones)
  bool ok = false;
};
RingSolution solveRings(const RingSystem& s, const ElevationParams& p);
/// Displacement of `p` (LiDAR frame) per radian of elevation: d p / d e.
Eigen::Vector3d elevationDerivative(const Eigen::Vector3d& p);

/// One pair's measurement.
struct ElevationPair {
  int64_t from_id = 0, to_id = 0;  ///< keyframe ids (older, newer)
  double baseline_m = 0;
  double delta_rad = 0, sigma_rad = 0;  ///< the total offset this pair measured, its formal sigma
  int correspondences = 0;
  double rms_m = 0;
  double range_bias_m = 0;  ///< the common range offset fitted with it (estimate_range_bias)
  bool used = false;        ///< counted in the estimate
};

/// What the estimator knows now (GCSLAM_STATUS, status.json).
struct ElevationEstimate {
  double delta_rad = 0, sigma_rad = 0;  ///< 0, infinity before any pair
  int pairs = 0;                        ///< counted
  double range_bias_m = 0;              ///< [m] weighted mean of the counted pairs' (a diagnostic)
  /// per_ring: every ring's offset [rad] (NaN for rings that saw no matched ground), their rms
  /// about the mean; the pairs' own weighted mean (what a common fit per pair gives) beside it.
  std::vector<double> ring_rad;
  double ring_rms_rad = 0;
  double pair_mean_rad = 0, pair_scatter_rad = 0;
  double applied_rad = 0;               ///< the correction incoming scans get now
  int64_t applied_utime = 0;            ///< [us] the scan it was (last) applied from; 0 never
  int applications = 0;
};

/// Pairs keyframes, estimates the offset and decides when to apply it. Not thread-safe.
class ElevationCalibrator {
 public:
  explicit ElevationCalibrator(const ElevationParams& p);
  const ElevationParams& params() const { return p_; }
  /// A keyframe's de-skewed scan (LiDAR frame at its sweep start, with the correction applied()
  /// already in it) at T_odom_lidar. Returns the pair it made, if any.
  std::optional<ElevationPair> addKeyframe(int64_t id, const Eigen::Isometry3d& T_odom_lidar,
                                           const std::vector<LidarPoint>& points, int num_rings);
  /// True when the estimate is confident and differs from the applied correction by more than
  /// reapply_deg (or was never applied): the caller corrects its map by `change` and from then on
  /// every scan by applied(). The kept keyframes are corrected here.
  bool shouldApply(int64_t utime, double* change_rad);
  double applied() const { return est_.applied_rad; }
  /// T_odom_lidar of a kept keyframe, if it is kept.
  std::optional<Eigen::Isometry3d> poseOf(int64_t id) const;
  const ElevationEstimate& estimate() const { return est_; }
  const std::vector<ElevationPair>& pairs() const { return pairs_; }

  /// One pair (exposed for the tests): `a` the older keyframe's ground points, `b` the newer's,
  /// both LiDAR frame with the correction `applied_rad` in them; T_a_b the odometry's relative pose.
  /// `fitted`, if given, gets the relative pose the fit ended at.
  ElevationPair solvePair(const std::vector<Eigen::Vector3f>& a, const std::vector<Eigen::Vector3f>& b,
                          const Eigen::Isometry3d& T_a_b, double applied_rad,
                          Eigen::Isometry3d* fitted = nullptr) const;
  /// The same pair's ring equations at the pose and offsets its common fit ended at (`pr`,
  /// `fitted`), added to `out`: `a_rings`, `b_rings` the rings of the points.
  void addRingEquations(const std::vector<Eigen::Vector3f>& a, const std::vector<int16_t>& a_rings,
                        const std::vector<Eigen::Vector3f>& b, const std::vector<int16_t>& b_rings,
                        const Eigen::Isometry3d& fitted, const ElevationPair& pr, double applied_rad,
                        RingSystem* out) const;

  void save(ByteWriter& w) const;
  void restore(ByteReader& r);

 private:
  struct Stored {
    int64_t id = 0;
    Eigen::Isometry3d T_odom_lidar = Eigen::Isometry3d::Identity();
    std::vector<Eigen::Vector3f> ground;  ///< LiDAR frame, with applied() in them
    std::vector<int16_t> rings;           ///< of `ground`
    int rings_seen = 0;                   ///< rings with kMinRingPoints ground points or more
  };
  ElevationPair makePair(const Stored& partner, const Stored& s, int num_rings);
  void updatePairs();  ///< the pairs' own weighted mean (the estimate without per_ring)
  void updateRings();  ///< the rings' solution and its jackknife sigma (per_ring)
  /// Pairs go to kJackknifeGroups groups, kJackknifeRun consecutive ones to a group (neighbouring
  /// pairs share ground); the sigma of the mean is the delete-a-group jackknife's.
  static constexpr int kJackknifeGroups = 8, kJackknifeRun = 2;

  ElevationParams p_;
  std::deque<Stored> kept_;
  std::vector<ElevationPair> pairs_;
  Eigen::Vector3d last_pair_at_ = Eigen::Vector3d::Zero();  ///< [m] odom frame: the last keyframe with ground
  bool sampled_ = false;                                    ///< a keyframe with ground is kept
  ElevationEstimate est_;
  std::vector<RingSystem> groups_;  ///< per_ring, once the ring count is known
  int ring_pairs_ = 0;              ///< pairs in groups_
  int pair_inliers_ = 0;            ///< pairs in the pairs' own mean
};

}  // namespace gcslam::odometry
