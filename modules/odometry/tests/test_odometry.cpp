#include <gtest/gtest.h>

#include <random>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <functional>
#include <cstdio>

#include "data_dir.hpp"
#include "gcslam/common/se3.hpp"
#include "gcslam/eval/evaluation.hpp"
#include "gcslam/io/kitti.hpp"
#include "gcslam/odometry/odometry.hpp"
#include "gcslam/simulator/simulator.hpp"

using namespace gcslam;
using namespace gcslam::odometry;

namespace {


// Runs the odometry core over a simulated or KITTI source, returning every scan's result;
// `imu_hook`, if given, may change each IMU sample before the core sees it.
std::vector<Result> runResults(io::EventSource& src, const Params& p,
                               const std::function<void(ImuSample&)>& imu_hook = {}) {
  Odometry odo(p);
  std::vector<Result> out;
  auto take = [&](std::vector<Result> rs) { out.insert(out.end(), rs.begin(), rs.end()); };
  while (auto e = src.next()) {
    if (auto* s = std::get_if<LidarScan>(&*e)) {
      take(odo.addScan(*s));
    } else if (auto* i = std::get_if<ImuSample>(&*e)) {
      if (imu_hook) imu_hook(*i);
      take(odo.addImu(*i));
    } else if (auto* w = std::get_if<WheelOdom>(&*e)) {
      take(odo.addWheel(*w));
    }
  }
  take(odo.flush());
  return out;
}

std::vector<StampedPose> poses(const std::vector<Result>& rs) {
  std::vector<StampedPose> out;
  for (const auto& r : rs) out.push_back({r.utime, r.T_odom_body});
  return out;
}

// The trajectory alone.
std::vector<StampedPose> runCore(io::EventSource& src, const Params& p) { return poses(runResults(src, p)); }

}  // namespace

TEST(Preintegration, MatchesTheExactTrajectoryAndItsBiasJacobians) {
  auto sp = sim::ScenarioParams::preset("demo");
  sp.world.trees_per_ha = sp.world.bushes_per_ha = 0;
  sim::Simulator s(sp);
  const auto& traj = s.trajectory();
  const double t0 = traj.startTime() + 20, T = 1.0, dt = 1.0 / 400, g = 9.80665;
  const Eigen::Vector3d bg(0.01, -0.02, 0.005), ba(0.05, 0.02, -0.03);
  Preintegration pre(bg, ba);
  for (int k = 0; k < static_cast<int>(T / dt); ++k) {
    const auto a = sim::ImuSim::ideal(traj, t0 + k * dt, g), b = sim::ImuSim::ideal(traj, t0 + (k + 1) * dt, g);
    pre.integrate(0.5 * (a.angular_velocity + b.angular_velocity) + bg, 0.5 * (a.specific_force + b.specific_force) + ba, dt);
  }
  const auto st0 = traj.at(t0), st1 = traj.at(t0 + T);
  Eigen::Matrix3d R;
  Eigen::Vector3d v, p;
  pre.predict(st0.T_world_body.linear(), st0.v_world, st0.T_world_body.translation(), g, &R, &v, &p);
  EXPECT_LT((p - st1.T_world_body.translation()).norm(), 0.005);
  EXPECT_LT((v - st1.v_world).norm(), 0.01);
  EXPECT_LT(rotationAngle(R.transpose() * st1.T_world_body.linear()) * 180 / M_PI, 0.01);
  EXPECT_NEAR(pre.dt(), T, 1e-9);
  // Bias Jacobians: the first-order correction to other biases matches re-integration.
  const Eigen::Vector3d bg2 = bg + Eigen::Vector3d(0.002, 0.001, -0.001), ba2 = ba + Eigen::Vector3d(0.01, -0.01, 0.02);
  Preintegration re(bg2, ba2);
  for (int k = 0; k < static_cast<int>(T / dt); ++k) {
    const auto a = sim::ImuSim::ideal(traj, t0 + k * dt, g), b = sim::ImuSim::ideal(traj, t0 + (k + 1) * dt, g);
    re.integrate(0.5 * (a.angular_velocity + b.angular_velocity) + bg, 0.5 * (a.specific_force + b.specific_force) + ba, dt);
  }
  EXPECT_LT((pre.deltaP(bg2, ba2) - re.dP()).norm(), 2e-4);
  EXPECT_LT((pre.deltaV(bg2, ba2) - re.dV()).norm(), 5e-4);
  EXPECT_LT(rotationAngle(pre.deltaR(bg2).transpose() * re.dR()), 1e-5);
  // The covariance is symmetric positive definite and grows with time.
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 9, 9>> es(pre.covariance());
  EXPECT_GT(es.eigenvalues().minCoeff(), 0);
  EXPECT_LT((pre.covariance() - pre.covariance().transpose()).norm(), 1e-12);
}

TEST(Prediction, WheelOdometryCorrectsAWrongVelocity) {
  // One scan interval of the demo route in motion; the previous velocity is 0.3 m/s wrong.
  auto sp = sim::ScenarioParams::preset("demo");
  sp.world.trees_per_ha = sp.world.bushes_per_ha = 0;
  sim::Simulator s(sp);
  const auto& traj = s.trajectory();
  const double t0 = traj.startTime() + 25, dt = 1.0 / 200, g = 9.80665;
  Preintegration pre(Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero());
  for (int k = 0; k < 20; ++k) {
    const auto a = sim::ImuSim::ideal(traj, t0 + k * dt, g), b = sim::ImuSim::ideal(traj, t0 + (k + 1) * dt, g);
    pre.integrate(0.5 * (a.angular_velocity + b.angular_velocity), 0.5 * (a.specific_force + b.specific_force), dt);
  }
  const auto st0 = traj.at(t0), st1 = traj.at(t0 + 20 * dt);
  const Eigen::Vector3d v_wrong = st0.v_world + Eigen::Vector3d(0.3, -0.2, 0);
  const auto imu_only = predictState(st0.T_world_body.linear(), st0.T_world_body.translation(), v_wrong, pre, g, std::nullopt);
  WheelVelocity w;
  w.v_body = st1.T_world_body.linear().transpose() * st1.v_world;
  w.sigma = Eigen::Vector3d(0.02, 0.02, 0.02);
  const auto fused = predictState(st0.T_world_body.linear(), st0.T_world_body.translation(), v_wrong, pre, g, w);
  EXPECT_FALSE(imu_only.used_wheel);
  EXPECT_TRUE(fused.used_wheel);
  EXPECT_GT((imu_only.v - st1.v_world).norm(), 0.3);  // the error carries over
  EXPECT_LT((fused.v - st1.v_world).norm(), 0.05);    // the wheels fix it
  EXPECT_LT((fused.p - st1.T_world_body.translation()).norm(), (imu_only.p - st1.T_world_body.translation()).norm());
  // With the true previous velocity and no wheels the prediction is the exact motion.
  const auto exact = predictState(st0.T_world_body.linear(), st0.T_world_body.translation(), st0.v_world, pre, g, std::nullopt);
  EXPECT_LT((exact.p - st1.T_world_body.translation()).norm(), 1e-3);
}

TEST(Deskew, RotatingSweepOfAWallBecomesStraight) {
  // Turning at 60 deg/s in front of a wall at x = 15: a sweep is smeared over 6 deg; with the
  // body motion de-skewing puts every wall point back on the plane.
  auto world = sim::makeBoxWorld({{{15, -60, -20}, {16, 60, 20}, sim::Material::Building}}, -50.0);
  std::vector<sim::PoseSample> samples;
  const double rate = M_PI / 3;
  for (int k = 0; k < 60; ++k) {
    sim::PoseSample p;
    p.t = 0.05 * k;
    p.p = Eigen::Vector3d(0, 0, 1);
    p.ypr = Eigen::Vector3d(rate * p.t, 0, 0);
    samples.push_back(p);
  }
  const sim::SplineTrajectory traj(samples, 0.05);
  sim::LidarSim lidar(sim::LidarParams::noiseFree(), 1);
  const double t0 = 1.0;
  LidarScan scan = lidar.scan(*world, traj, t0, 0);
  const Eigen::Isometry3d T0 = traj.pose(t0);
  auto wallError = [&](const std::vector<LidarPoint>& pts) {
    double worst = 0;
    int n = 0;
    for (const auto& q : pts) {
      const Eigen::Vector3d w = T0 * Eigen::Vector3d(q.x, q.y, q.z);
      if (w.x() < 10) continue;
      worst = std::max(worst, std::abs(w.x() - 15));
      ++n;
    }
    EXPECT_GT(n, 200);
    return worst;
  };
  EXPECT_GT(wallError(scan.points), 0.3) << "the raw sweep is distorted";
  const Eigen::Isometry3d d = T0.inverse() * traj.pose(t0 + 0.1);
  deskew(scan.points, Eigen::Isometry3d::Identity(), d, 0.1);
  EXPECT_LT(wallError(scan.points), 0.01);
}

TEST(Features, EdgesOnTheBoxCornersAndPlanesOnItsFaces) {
  // A 6 m box seen from 10 m, two faces in view: edge features on its vertical corners (the
  // one between the faces, and the silhouettes against the background), planar ones on the
  // faces.
  auto world = sim::makeBoxWorld({{{9, -3, -5}, {15, 3, 5}, sim::Material::Building}}, -1.5);
  std::vector<sim::PoseSample> samples;
  for (int k = 0; k < 10; ++k) {
    sim::PoseSample p;
    p.t = 0.05 * k;
    p.p = Eigen::Vector3d(0, 6, 0);
    p.ypr = Eigen::Vector3d(-0.46, 0, 0);
    samples.push_back(p);
  }
  sim::LidarSim lidar(sim::LidarParams::noiseFree(), 1);
  const sim::SplineTrajectory traj(samples, 0.05);
  const LidarScan scan = lidar.scan(*world, traj, 0.1, 0);
  const Features f = extractFeatures(scan.points, 16, FeatureParams{});
  const Eigen::Isometry3d T = traj.pose(0.1);
  int on_corner = 0;
  for (const auto& e : f.edges) {
    const Eigen::Vector3d w = T * e.cast<double>();
    // Distance to the nearest vertical box edge (x in {9, 15}, y in {-3, 3}).
    double best = 1e9;
    for (double x : {9.0, 15.0})
      for (double y : {-3.0, 3.0}) best = std::min(best, std::hypot(w.x() - x, w.y() - y));
    if (best < 0.3) ++on_corner;
  }
  ASSERT_GE(f.edges.size(), 5u);
  EXPECT_GE(on_corner, static_cast<int>(0.8 * f.edges.size())) << on_corner << " of " << f.edges.size();
  int on_face = 0;
  for (const auto& p : f.planes) {
    const Eigen::Vector3d w = T * p.cast<double>();
    const bool ground = std::abs(w.z() + 1.5) < 0.05;
    const bool face = (std::abs(w.x() - 9) < 0.05 || std::abs(w.y() - 3) < 0.05 || std::abs(w.y() + 3) < 0.05);
    on_face += ground || face;
  }
  EXPECT_GE(on_face, static_cast<int>(0.95 * f.planes.size()));
  EXPECT_GT(f.planes.size(), 1000u);
}

TEST(Features, SilhouettesOfAPostAreRejectedOnRequest) {
  // A 0.3 m post 6 m ahead of a wall: its sides are the near side of range steps (silhouettes,
  // which move over a round object as the viewpoint moves). LOAM, and the default, keep them as
  // edges; reject_silhouettes drops every feature within five points of such a step.
  auto world = sim::makeBoxWorld({{{5.85, -0.15, -1.5}, {6.15, 0.15, 3}, sim::Material::Pole},
                                  {{15, -10, -5}, {16, 10, 5}, sim::Material::Building}},
                                 -1.5);
  std::vector<sim::PoseSample> samples;
  for (int k = 0; k < 10; ++k) {
    sim::PoseSample p;
    p.t = 0.05 * k;
    samples.push_back(p);
  }
  sim::LidarSim lidar(sim::LidarParams::noiseFree(), 1);
  const sim::SplineTrajectory traj(samples, 0.05);
  const LidarScan scan = lidar.scan(*world, traj, 0.1, 0);
  const Eigen::Isometry3d T = traj.pose(0.1);
  auto onPostSides = [&](const std::vector<Eigen::Vector3f>& pts) {
    int n = 0;
    for (const auto& e : pts) {
      const Eigen::Vector3d w = T * e.cast<double>();
      // On the post (not the ground), in the outer 3 cm of its 0.3 m face.
      n += w.x() > 5.8 && w.x() < 6.2 && w.z() > -1.3 && std::abs(w.y()) > 0.12 && std::abs(w.y()) < 0.2;
    }
    return n;
  };
  FeatureParams p;
  const Features kept = extractFeatures(scan.points, 16, p);
  p.reject_silhouettes = true;
  const Features rejected = extractFeatures(scan.points, 16, p);
  EXPECT_GE(onPostSides(kept.edges), 5);
  EXPECT_EQ(onPostSides(rejected.edges) + onPostSides(rejected.planes), 0);
  EXPECT_GT(rejected.planes.size(), 500u);  // the wall and the ground stay
}

TEST(LocalMap, SlidingWindowIsTheSameOnOneAndTwoThreads) {
  // Five keyframes of random features into a window of three: each voxel keeps the newest
  // keyframe's point, and the trees built side by side equal the ones built one after another.
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(-10, 10);
  LocalMap one(3, 0.2, 0.4, 1), two(3, 0.2, 0.4, 2);
  for (int k = 0; k < 5; ++k) {
    std::vector<Eigen::Vector3f> edges(500), planes(2000);
    for (auto& p : edges) p = {u(rng), u(rng), u(rng)};
    for (auto& p : planes) p = {u(rng), u(rng), u(rng)};
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.translation() << 0.5 * k, 0, 0;
    one.add(k, T, edges, planes);
    two.add(k, T, edges, planes);
    ASSERT_EQ(one.edges()->size(), two.edges()->size());
    ASSERT_EQ(one.planes()->size(), two.planes()->size());
    // The newest keyframe's points (those its own voxel filter keeps) are all in the map.
    std::vector<Eigen::Vector3f> world;
    for (const auto& p : planes) world.push_back(p + Eigen::Vector3f(0.5f * k, 0, 0));
    world = voxelDownsample(world, 0.4);
    std::vector<Eigen::Vector3f> a, b;
    for (size_t i = 0; i < world.size(); i += 37) {
      const Eigen::Vector3f& q = world[i];
      ASSERT_EQ(two.planes()->nearest(q, 1, 1e-4f, &b), 1) << "keyframe " << k << " point " << i;
      one.planes()->nearest(q + Eigen::Vector3f(0.05f, 0, 0), 5, 1.0f, &a);
      two.planes()->nearest(q + Eigen::Vector3f(0.05f, 0, 0), 5, 1.0f, &b);
      EXPECT_EQ(a, b);
    }
  }
  // Three keyframes of at most 2000 plane points each, after voxel merging.
  EXPECT_LE(two.planes()->size(), 6000u);
  EXPECT_GT(two.planes()->size(), 4000u);
}

TEST(Registration, RecoversAKnownTransformOfARealKittiScan) {
  const auto drive = testdata::kittiDrive0013();
  GCSLAM_REQUIRE_DATA(drive);
  io::KittiDrive d(drive);
  const LidarScan s = d.readScan(20);
  Features f = extractFeatures(s.points, 64, FeatureParams{});
  f.planes = voxelDownsample(f.planes, 0.5);
  LocalMap map(20, 0.2, 0.4);
  map.add(0, Eigen::Isometry3d::Identity(), f.edges, f.planes);
  // The same scan moved by a known transform: registration from identity must undo it.
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = rotationYpr(2.0 * M_PI / 180, 0.5 * M_PI / 180, -0.3 * M_PI / 180);
  T.translation() << 0.6, -0.25, 0.08;
  Features moved;
  for (const auto& e : f.edges) moved.edges.push_back((T.inverse() * e.cast<double>()).cast<float>());
  for (const auto& p : f.planes) moved.planes.push_back((T.inverse() * p.cast<double>()).cast<float>());
  const auto r = registerScan(moved, map, Eigen::Isometry3d::Identity(), RegistrationParams{});
  EXPECT_LT((r.T.translation() - T.translation()).norm(), 0.02);
  EXPECT_LT(rotationAngle(r.T.linear().transpose() * T.linear()) * 180 / M_PI, 0.05);
  EXPECT_FALSE(r.degenerate);
  EXPECT_GT(r.planes_used, 500);
}

TEST(Registration, AnalyticQuaternionJacobianMatchesFiniteDifferences) {
  const Eigen::Quaterniond q = Eigen::Quaterniond(0.9, 0.2, -0.3, 0.25).normalized();
  const double x[4] = {q.x(), q.y(), q.z(), q.w()};
  const Eigen::Vector3d p(3.0, -1.5, 0.7);
  Eigen::Matrix<double, 3, 4> J;
  const Eigen::Vector3d r = rotateWithJacobian(x, p, &J);
  EXPECT_LT((r - q * p).norm(), 1e-12);
  for (int k = 0; k < 4; ++k) {
    double a[4] = {x[0], x[1], x[2], x[3]}, b[4] = {x[0], x[1], x[2], x[3]};
    a[k] += 1e-6;
    b[k] -= 1e-6;
    const Eigen::Vector3d d = (rotateWithJacobian(a, p, nullptr) - rotateWithJacobian(b, p, nullptr)) / 2e-6;
    EXPECT_LT((d - J.col(k)).norm(), 1e-6) << "column " << k;
  }
}

TEST(Odometry, SimulatedDemoLoopDriftsLittle) {
  auto sp = sim::ScenarioParams::preset("demo");
  sp.duration_s = 40;
  sim::Simulator s(sp);
  const auto est = runCore(s, Params{});
  ASSERT_GT(est.size(), 390u);
  eval::EvalOptions o;
  o.segments = {20, 40};
  const auto e = eval::evaluate(*s.groundTruth(), est, eval::Pairing::ByTime, o);
  // Measured 2026-12-15 (40 s, seed 1): ATE 0.021 m, t_rel 0.254 %, worst height error
  // 0.025 m; broken matching gives metres.
  EXPECT_LT(e.ate.stats.rmse, 0.03);
  EXPECT_LT(e.kitti.t_rel_pct, 0.35);
  EXPECT_LT(e.z.abs_err.max, 0.035);
}

// A gyro bias that appears after the static start (a temperature step): the initial static
// estimate misses it, the update from the matched rotations has to find it.
TEST(Odometry, GyroBiasStepIsEstimatedFromTheMatchedRotations) {
  auto sp = sim::ScenarioParams::preset("demo");
  sp.duration_s = 40;
  sp.imu.gyro_turn_on_bias = 0;
  sp.imu.gyro_bias_rw = 0;
  const Eigen::Vector3d step(0.002, -0.003, 0.006);  // [rad/s], 0.38 deg/s in all
  auto run = [&](bool estimate, std::vector<StampedPose>* est, double* median_pred_err = nullptr) {
    sim::Simulator s(sp);
    Params p;
    p.estimate_gyro_bias = estimate;
    int64_t t0 = -1;
    const auto rs = runResults(s, p, [&](ImuSample& m) {
      if (t0 < 0) t0 = m.utime;
      if (m.utime - t0 > 3'000'000) m.angular_velocity += step;
    });
    *est = poses(rs);
    std::vector<double> errs;
    for (const auto& r : rs)
      if (r.utime - rs.front().utime > 10'000'000) errs.push_back(r.prediction_error_rad);
    std::nth_element(errs.begin(), errs.begin() + errs.size() / 2, errs.end());
    if (median_pred_err) *median_pred_err = errs[errs.size() / 2];
    return rs.back().gyro_bias;
  };
  std::vector<StampedPose> with, without;
  double pred_with = 0, pred_without = 0;
  const Eigen::Vector3d bg = run(true, &with, &pred_with), bg_off = run(false, &without, &pred_without);
  EXPECT_LT((bg - step).norm(), 0.25 * step.norm()) << "estimate " << bg.transpose();
  EXPECT_LT(bg_off.norm(), 1e-3);  // the static start saw no bias
  eval::EvalOptions o;
  o.segments = {20, 40};
  const auto gt = *sim::Simulator(sp).groundTruth();
  const auto e_with = eval::evaluate(gt, with, eval::Pairing::ByTime, o), e_without = eval::evaluate(gt, without, eval::Pairing::ByTime, o);
  // Estimating the bias does better where it matters, in the prediction the matching starts
  // from (0.72 mrad of unmodelled rotation per scan): median attitude error of the prediction
  // after the first 10 s measured 0.45 mrad with the estimate and 0.81 mrad without; the
  // trajectory, which the matching corrects either way, only a little (ATE 0.017 m, 0.018 m).
  EXPECT_LT(pred_with, 0.7 * pred_without);
  EXPECT_LT(e_with.ate.stats.rmse, 0.025);
  std::printf("gyro bias estimate %.4f %.4f %.4f rad/s (true %.4f %.4f %.4f); prediction error %.2f mrad "
              "(%.2f without); ATE %.3f m (%.3f m without)\n",
              bg.x(), bg.y(), bg.z(), step.x(), step.y(), step.z(), 1e3 * pred_with, 1e3 * pred_without,
              e_with.ate.stats.rmse, e_without.ate.stats.rmse);
}

TEST(Odometry, KittiDrive0013) {
  const auto drive = testdata::kittiDrive0013();
  GCSLAM_REQUIRE_DATA(drive);
  io::KittiSource src(drive);
  const auto est = runCore(src, Params{});
  ASSERT_GT(est.size(), 140u);
  const auto gt = *src.groundTruth();
  const auto e = eval::evaluate(gt, est, eval::Pairing::ByTime, eval::EvalOptions{});
  const double end_err = (e.matched.est.back().T.translation() - e.matched.gt.back().T.translation()).norm();
  // Measured with the defaults: ATE 0.331 m, t_rel 0.601 %, end-point 0.30 m = 0.17 % after
  // alignment (docs/BENCHMARKS.md). A broken front-end gives 4-15 % (noise edges), diverges
  // (no edges), or 1.1 % t_rel (no translation de-skewing).
  EXPECT_LT(e.ate.stats.rmse, 0.40);
  EXPECT_LT(e.kitti.t_rel_pct, 0.75);
  EXPECT_LT(end_err / e.path_length_m, 0.0025);
  // Against the OXTS's integrated velocity, whose positions do not share the GPS's few
  // decimetres of wander (the two OXTS tracks differ by ATE 0.31 m): measured 0.174 m with the
  // defaults, 0.143 m with configs/kitti.yaml.
  const auto ev = eval::evaluate(src.velocityReference(), est, eval::Pairing::ByTime, eval::EvalOptions{});
  EXPECT_LT(ev.ate.stats.rmse, 0.25);
  // The car is moving at 12 m/s from the first scan: the bootstrap (the second scan registered
  // against the first) gives the first step its length; without it the start is 0.8 m of 1.2.
  const double step_est = (est[1].T.translation() - est[0].T.translation()).norm();
  const double step_gt = (gt[1].T.translation() - gt[0].T.translation()).norm();
  EXPECT_NEAR(step_est, step_gt, 0.05 * step_gt);
}

TEST(OdometryParams, ValuesOutsideTheirRangesAreRefusedBeforeAnythingRuns) {
  // Defects: negative keyframe distances, zero or negative voxel sizes, zero sectors or
  // iterations, a minimum range above the maximum, absurd thread counts were taken; and
  // registration.outer_iterations: 1000000000 ran forever.
  auto error = [](const std::string& yaml) {
    try {
      odometry::Params::fromYaml(config::Config::fromText(yaml, "o.yaml").section("odometry"));
    } catch (const config::ConfigError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_EQ(error("odometry: {}\n"), "");
  for (const char* bad : {"odometry:\n  keyframe_distance_m: -1\n", "odometry:\n  scan_plane_voxel_m: 0\n",
                          "odometry:\n  map_edge_voxel_m: -0.2\n", "odometry:\n  features:\n    sectors: 0\n",
                          "odometry:\n  registration:\n    outer_iterations: 0\n",
                          "odometry:\n  registration:\n    outer_iterations: 1000000000\n",
                          "odometry:\n  registration:\n    solver_iterations: 0\n",
                          "odometry:\n  threads: 100000\n", "odometry:\n  threads: 0\n"}) {
    const std::string e = error(bad);
    EXPECT_NE(e.find("is outside its range"), std::string::npos) << bad << " -> " << e;
    EXPECT_NE(e.find("o.yaml: key 'odometry."), std::string::npos) << e;
  }
  const std::string e = error("odometry:\n  features:\n    min_range_m: 50\n    max_range_m: 20\n");
  EXPECT_NE(e.find("min_range_m (50.000000) must be below max_range_m"), std::string::npos) << e;
}
