// Metrics on constructed trajectories whose answers are known analytically.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "gcslam/common/se3.hpp"
#include "gcslam/eval/evaluation.hpp"

using namespace gcslam;
using namespace gcslam::eval;

namespace {

// A 3D figure-eight-ish route with turns and height changes, 1 pose per 0.1 s.
std::vector<StampedPose> route(int n = 400) {
  std::vector<StampedPose> v;
  for (int i = 0; i < n; ++i) {
    const double s = 0.05 * i;
    StampedPose p;
    p.utime = 1000000 + 100000LL * i;
    p.T.translation() << 30 * std::sin(s), 20 * std::sin(2 * s), 2 * std::sin(0.5 * s);
    p.T.linear() = rotationYpr(std::atan2(40 * std::cos(2 * s), 30 * std::cos(s)), 0.02 * std::sin(s), 0.01);
    v.push_back(p);
  }
  return v;
}

std::vector<StampedPose> transformed(const std::vector<StampedPose>& v, const Eigen::Isometry3d& T,
                                     double scale = 1.0) {
  std::vector<StampedPose> out = v;
  for (auto& p : out) {
    p.T.translation() = scale * (T * p.T.translation());
    p.T.linear() = T.linear() * p.T.linear();
  }
  return out;
}

Eigen::Isometry3d someTransform() {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = rotationYpr(1.1, -0.3, 0.2);
  T.translation() << 12.0, -5.0, 3.0;
  return T;
}

}  // namespace

TEST(Metrics, OffsetAndRotationVanishAfterSe3Alignment) {
  const auto gt = route();
  const auto est = transformed(gt, someTransform());
  EvalOptions o;
  o.align = Align::SE3;
  const auto e = evaluate(gt, est, Pairing::ByTime, o);
  EXPECT_LT(e.ate.stats.rmse, 1e-9);
  EXPECT_LT(e.rpe.trans_m.max, 1e-9);
  EXPECT_LT(e.z.abs_err.max, 1e-9);
  // Without alignment the error is the displacement of each point.
  o.align = Align::None;
  const auto raw = evaluate(gt, est, Pairing::ByTime, o);
  double sum = 0;
  for (size_t i = 0; i < gt.size(); ++i)
    sum += std::pow((est[i].T.translation() - gt[i].T.translation()).norm(), 2);
  EXPECT_NEAR(raw.ate.stats.rmse, std::sqrt(sum / gt.size()), 1e-9);
  EXPECT_GT(raw.ate.stats.rmse, 5.0);
  // RPE and the KITTI metric are relative: no alignment needed for a rigid transform.
  EXPECT_LT(raw.rpe.trans_m.max, 1e-9);
  EXPECT_LT(raw.kitti.t_rel_pct, 1e-9);
  // Origin alignment also recovers a rigid transform exactly.
  o.align = Align::Origin;
  EXPECT_LT(evaluate(gt, est, Pairing::ByTime, o).ate.stats.rmse, 1e-9);
}

TEST(Metrics, ScaledCopyIsZeroOnlyWithSim3) {
  const auto gt = route();
  const auto est = transformed(gt, someTransform(), 0.8);
  EvalOptions o;
  o.align = Align::Sim3;
  const auto sim = evaluate(gt, est, Pairing::ByTime, o);
  EXPECT_LT(sim.ate.stats.rmse, 1e-9);
  EXPECT_NEAR(sim.alignment.s, 1 / 0.8, 1e-9);
  o.align = Align::SE3;
  EXPECT_GT(evaluate(gt, est, Pairing::ByTime, o).ate.stats.rmse, 1.0);
}

TEST(Metrics, GaussianNoiseRmseWithinItsConfidenceBand) {
  const auto gt = route(4000);
  auto est = gt;
  std::mt19937 rng(42);
  const double sigma = 0.1;
  std::normal_distribution<double> noise(0, sigma);
  for (auto& p : est) p.T.translation() += Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
  EvalOptions o;
  o.align = Align::None;
  const auto e = evaluate(gt, est, Pairing::ByTime, o);
  // E[|n|^2] = 3 sigma^2; the RMSE over 4000 samples is within about 1.1 % (1 std) of that.
  EXPECT_NEAR(e.ate.stats.rmse, sigma * std::sqrt(3.0), 0.04 * sigma * std::sqrt(3.0));
  // The z error is half-normal: its RMSE is sigma.
  EXPECT_NEAR(e.z.abs_err.rmse, sigma, 0.04 * sigma);
}

TEST(Metrics, ClosedLoopHeightStepIsReportedAndWarned) {
  // A 2 km circle that returns to its start; the estimate climbs linearly by 3 m.
  std::vector<StampedPose> gt, est;
  const int n = 2000;
  const double r = 2000 / (2 * M_PI);
  for (int i = 0; i <= n; ++i) {
    const double a = 2 * M_PI * i / n;
    StampedPose p;
    p.utime = 100000LL * i;
    p.T.translation() << r * std::cos(a), r * std::sin(a), 0;
    p.T.linear() = rotationYpr(a + M_PI / 2, 0, 0);
    gt.push_back(p);
    p.T.translation().z() = 3.0 * i / n;
    est.push_back(p);
  }
  EvalOptions o;
  o.align = Align::None;
  const auto e = evaluate(gt, est, Pairing::ByTime, o);
  EXPECT_NEAR(e.z.start_end_height_m, 3.0, 1e-9);
  EXPECT_NEAR(e.z.gt_start_end_height_m, 0.0, 1e-9);
  EXPECT_TRUE(e.z.closed_route);
  EXPECT_TRUE(e.z.warped);
  EXPECT_NEAR(e.z.abs_err.max, 3.0, 1e-9);
  EXPECT_NEAR(e.path_length_m, 2000, 0.1);
  bool warned = false;
  for (const auto& w : e.warnings) warned |= w.find("2 m") != std::string::npos;
  EXPECT_TRUE(warned);
  // 1.5 m is below the threshold.
  for (auto& p : est) p.T.translation().z() *= 0.5;
  EXPECT_FALSE(evaluate(gt, est, Pairing::ByTime, o).z.warped);
}

TEST(Metrics, KittiMetricHandComputedTwoSegments) {
  // Ground truth: 22 poses along x, 1 m apart. With 10 m segments every 10 frames the devkit
  // takes (0 -> 11) and (10 -> 21): the first frame more than 10 m away.
  std::vector<StampedPose> gt, est;
  for (int i = 0; i < 22; ++i) {
    StampedPose p;
    p.utime = 100000LL * i;
    p.T.translation() << i, 0, 0;
    gt.push_back(p);
    // Estimate: same positions, heading turning 1 mrad per frame.
    p.T.linear() = rotationYpr(0.001 * i, 0, 0);
    est.push_back(p);
  }
  const auto k = kittiMetric(associateByIndex(gt, est), {10.0}, 10);
  ASSERT_EQ(k.segments, 2);
  // Both segments: rotation error 11 mrad over 10 m. Segment (0, 11): no translation error.
  // Segment (10, 21): the estimate's 11 m displacement seen from a frame turned by 10 mrad,
  // |t| = 2 * 11 * sin(5 mrad).
  const double t2 = 2 * 11 * std::sin(0.005) / 10;
  EXPECT_NEAR(k.t_rel_pct, 100 * (0 + t2) / 2, 1e-9);
  EXPECT_NEAR(k.r_rel_deg_per_100m, 100 * (0.011 / 10) * 180 / M_PI, 1e-9);

  // A 1 % scale error along the route: t_rel = 1.1 m per 10 m segment... exactly 11 * 0.01 / 10.
  for (int i = 0; i < 22; ++i) {
    est[i].T = Eigen::Isometry3d::Identity();
    est[i].T.translation() << 1.01 * i, 0, 0;
  }
  const auto s = kittiMetric(associateByIndex(gt, est), {10.0}, 10);
  EXPECT_NEAR(s.t_rel_pct, 100 * 0.11 / 10, 1e-9);
  EXPECT_NEAR(s.r_rel_deg_per_100m, 0, 1e-12);
  // No segment fits a route shorter than the length.
  EXPECT_EQ(kittiMetric(associateByIndex(gt, est), {100.0}, 10).segments, 0);
}

TEST(Metrics, RpeByDistanceAndFrames) {
  std::vector<StampedPose> gt, est;
  for (int i = 0; i < 101; ++i) {
    StampedPose p;
    p.utime = 100000LL * i;
    p.T.translation() << 0.5 * i, 0, 0;
    gt.push_back(p);
    p.T.translation() << 0.5 * 1.02 * i, 0, 0;  // 2 % too long
    est.push_back(p);
  }
  RpeOptions o;
  o.unit = DeltaUnit::Meters;
  o.delta = 10;
  const auto r = rpe(associateByIndex(gt, est), o);
  EXPECT_EQ(r.trans_m.n, 5);  // 50 m in 10 m pairs
  EXPECT_NEAR(r.trans_pct.mean, 2.0, 1e-9);
  EXPECT_NEAR(r.trans_m.mean, 0.2, 1e-9);
  o.unit = DeltaUnit::Frames;
  o.delta = 1;
  const auto f = rpe(associateByIndex(gt, est), o);
  EXPECT_EQ(f.trans_m.n, 100);
  EXPECT_NEAR(f.trans_m.mean, 0.01, 1e-9);
  // Standing still: pairs without motion carry no percentage (it would be unbounded).
  std::vector<StampedPose> still(gt.begin(), gt.begin() + 10);
  for (auto& p : still) p.T.translation().setZero();
  auto moved = still;
  for (auto& p : moved) p.T.translation().x() += 0.001 * (p.utime / 100000);
  const auto s = rpe(associateByIndex(still, moved), o);
  EXPECT_EQ(s.trans_m.n, 9);
  EXPECT_EQ(s.trans_pct.n, 0);
}

TEST(Metrics, AssociationByTime) {
  const auto gt = route(50);
  auto est = gt;
  for (size_t i = 0; i < est.size(); ++i) est[i].utime += (i % 2 ? 5000 : -4000);
  est[10].utime += 20000;  // 16 ms or more from every ground-truth pose
  const auto m = associateByTime(gt, est, 0.01);
  EXPECT_EQ(m.gt.size(), 49u);
  for (size_t i = 0; i < m.gt.size(); ++i)
    EXPECT_LE(std::llabs(m.gt[i].utime - m.est[i].utime), 10000);
}

TEST(Metrics, UmeyamaRecoversSimilarity) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-10, 10);
  std::vector<Eigen::Vector3d> from, to;
  const Eigen::Isometry3d T = someTransform();
  for (int i = 0; i < 50; ++i) {
    from.emplace_back(u(rng), u(rng), u(rng));
    to.push_back(2.5 * (T.linear() * from.back()) + T.translation());
  }
  const Sim3 a = umeyama(from, to, true);
  EXPECT_NEAR(a.s, 2.5, 1e-9);
  EXPECT_TRUE(a.R.isApprox(T.linear(), 1e-9));
  EXPECT_TRUE(a.t.isApprox(T.translation(), 1e-9));
  EXPECT_THROW(umeyama({from[0], from[1]}, {to[0], to[1]}, false), std::invalid_argument);
}

TEST(Metrics, StatsAsEvo) {
  const Stats s = statsOf({1, 2, 3, 4});
  EXPECT_DOUBLE_EQ(s.mean, 2.5);
  EXPECT_DOUBLE_EQ(s.median, 2.5);
  EXPECT_DOUBLE_EQ(s.rmse, std::sqrt(7.5));
  EXPECT_DOUBLE_EQ(s.std, std::sqrt(1.25));  // population std, as numpy's default
  EXPECT_EQ(s.n, 4);
}

TEST(Metrics, UpAxisRotatesKittiCameraFrameToZUp) {
  const Eigen::Matrix3d R = upAxisRotation("-y");
  // KITTI camera: x right, y down, z forward -> ours: x forward, y left, z up.
  EXPECT_TRUE((R * Eigen::Vector3d(0, 0, 1)).isApprox(Eigen::Vector3d(1, 0, 0)));
  EXPECT_TRUE((R * Eigen::Vector3d(0, -1, 0)).isApprox(Eigen::Vector3d(0, 0, 1)));
  EXPECT_TRUE((R * Eigen::Vector3d(-1, 0, 0)).isApprox(Eigen::Vector3d(0, 1, 0)));
  EXPECT_NEAR(R.determinant(), 1.0, 1e-12);
  EXPECT_TRUE(upAxisRotation("z").isIdentity());
  EXPECT_THROW(upAxisRotation("w"), std::invalid_argument);
  // A climb along camera -y shows as a height change once rotated.
  std::vector<StampedPose> gt, est;
  for (int i = 0; i < 10; ++i) {
    StampedPose p;
    p.utime = 100000LL * i;
    p.T.translation() << 0, 0, i;
    gt.push_back(p);
    p.T.translation() << 0, -0.1 * i, i;
    est.push_back(p);
  }
  EvalOptions o;
  o.align = Align::None;
  o.up_axis = "-y";
  EXPECT_NEAR(evaluate(gt, est, Pairing::ByTime, o).z.start_end_height_m, 0.9, 1e-9);
  o.up_axis = "z";
  EXPECT_NEAR(evaluate(gt, est, Pairing::ByTime, o).z.start_end_height_m, 9.0, 1e-9);
}
