#include <gtest/gtest.h>

#include "gcslam/lcm/convert.hpp"
#include "gcslam/common/se3.hpp"
#include "gcslam/lcm/wire.hpp"

#include <cmath>
#include <limits>

using namespace gcslam;

TEST(LcmConvert, LidarScanRoundTrip) {
  LidarScan s;
  s.utime = 1317042651106324;
  s.frame_id = "velodyne";
  s.sweep_duration = 0.1035f;
  s.num_rings = 64;
  s.T_body_lidar.linear() = rotationYpr(0.01, -0.02, 0.03);
  s.T_body_lidar.translation() << 0.81, -0.32, 0.8;
  for (int i = 0; i < 100; ++i)
    s.points.push_back({0.1f * i, -0.2f * i, 0.01f * i, static_cast<float>(i), static_cast<int16_t>(i % 64), 0.001f * i});
  const LidarScan r = gcslam::lcm::fromLcm(gcslam::lcm::toLcm(s));
  EXPECT_EQ(r.utime, s.utime);
  EXPECT_EQ(r.frame_id, s.frame_id);
  EXPECT_EQ(r.num_rings, 64);
  EXPECT_FLOAT_EQ(r.sweep_duration, s.sweep_duration);
  EXPECT_TRUE(r.T_body_lidar.isApprox(s.T_body_lidar, 1e-12));
  ASSERT_EQ(r.points.size(), s.points.size());
  for (size_t i = 0; i < s.points.size(); ++i) {
    EXPECT_EQ(r.points[i].x, s.points[i].x);
    EXPECT_EQ(r.points[i].ring, s.points[i].ring);
    EXPECT_EQ(r.points[i].t, s.points[i].t);
  }
}

TEST(LcmConvert, ImuGpsWheelRoundTrip) {
  ImuSample imu;
  imu.utime = 5;
  imu.angular_velocity << 0.1, -0.2, 0.3;
  imu.specific_force << 0.5, 0.2, 9.8;
  const ImuSample ri = gcslam::lcm::fromLcm(gcslam::lcm::toLcm(imu));
  EXPECT_FALSE(ri.q_world_body.has_value());
  EXPECT_TRUE(ri.specific_force.isApprox(imu.specific_force));
  imu.q_world_body = Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()));
  EXPECT_TRUE(gcslam::lcm::fromLcm(gcslam::lcm::toLcm(imu)).q_world_body->isApprox(*imu.q_world_body));

  GpsFix f;
  f.utime = 6;
  f.fix_type = FixType::Float;
  f.latitude_deg = 49.0;
  f.longitude_deg = 8.4;
  f.altitude_m = 110;
  f.cov_enu << 0.1, 0.01, 0, 0.01, 0.2, 0, 0, 0, 0.4;
  f.heading_enu_rad = 0.7;
  f.heading_sigma_rad = 0.01;
  const GpsFix rf = gcslam::lcm::fromLcm(gcslam::lcm::toLcm(f));
  EXPECT_EQ(rf.fix_type, FixType::Float);
  EXPECT_TRUE(rf.cov_enu.isApprox(f.cov_enu));
  EXPECT_DOUBLE_EQ(*rf.heading_enu_rad, 0.7);

  WheelOdom w;
  w.utime = 7;
  w.linear_velocity << 1.5, 0, 0;
  w.angular_velocity << 0, 0, 0.2;
  EXPECT_TRUE(gcslam::lcm::fromLcm(gcslam::lcm::toLcm(w)).angular_velocity.isApprox(w.angular_velocity));
}

TEST(LcmConvert, RejectsInconsistentMessages) {
  LidarScan s;
  s.points.resize(3);
  auto m = gcslam::lcm::toLcm(s);
  m.ring.pop_back();
  EXPECT_THROW(gcslam::lcm::fromLcm(m), std::invalid_argument);
  auto g = gcslam::lcm::toLcm(GpsFix{});
  g.fix_type = 9;
  EXPECT_THROW(gcslam::lcm::fromLcm(g), std::invalid_argument);
}

namespace {

namespace glcm = gcslam::lcm;

/// Encoded and decoded again, as a subscriber gets it. (Inlined for nine types here, lcm-gen's
/// decode() reads as "maybe uninitialised" to GCC 12: it declares the type hash, then fills it
/// through a pointer whose success it checks. A false positive in generated code.)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
template <class Msg>
Msg overTheWire(const Msg& m) {
  std::vector<uint8_t> buf(static_cast<size_t>(m.getEncodedSize()));
  m.encode(buf.data(), 0, static_cast<int>(buf.size()));
  EXPECT_TRUE(glcm::wire::check<Msg>(buf.data(), static_cast<int64_t>(buf.size())).ok);
  Msg back;
  EXPECT_EQ(back.decode(buf.data(), 0, static_cast<int>(buf.size())), static_cast<int>(buf.size()));
  return back;
}
#pragma GCC diagnostic pop

Eigen::Isometry3d somePose(double k) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = rotationYpr(0.3 * k, -0.1 * k, 0.05 * k);
  T.translation() << 1.5 * k, -2.0 * k, 0.25 * k;
  return T;
}

Matrix6d someCovariance() {
  Matrix6d C = Matrix6d::Identity() * 1e-4;
  C(0, 1) = C(1, 0) = 2e-5;
  C(5, 5) = 3e-6;
  return C;
}

}  // namespace

TEST(LcmConvert, EveryModuleMessageRoundTrips) {
  OdometryEstimate e;
  e.utime = 1'700'000'000'000'000;
  e.T_odom_body = somePose(1);
  e.v_body << 3, 0.1, -0.05;
  e.w_body << 0.01, 0.02, 0.3;
  e.covariance = someCovariance();
  e.health = OdometryHealth::Degraded;
  const OdometryEstimate re = glcm::fromLcm(overTheWire(glcm::toLcm(e)));
  EXPECT_EQ(re.utime, e.utime);
  EXPECT_TRUE(re.T_odom_body.isApprox(e.T_odom_body, 1e-12));
  EXPECT_EQ(re.v_body, e.v_body);
  EXPECT_EQ(re.w_body, e.w_body);
  EXPECT_EQ(re.covariance, e.covariance);
  EXPECT_EQ(re.health, OdometryHealth::Degraded);

  Keyframe k;
  k.id = 7;
  k.utime = e.utime;
  k.T_odom_body = somePose(2);
  k.rel_covariance = someCovariance();
  k.cloud = {{1.0f, 2.0f, 3.0f}, {-4.0f, 5.5f, 0.25f}};
  const Keyframe rk = glcm::fromLcm(overTheWire(glcm::toLcm(k)));
  EXPECT_EQ(rk.id, 7);
  EXPECT_TRUE(rk.T_odom_body.isApprox(k.T_odom_body, 1e-12));
  EXPECT_EQ(rk.rel_covariance, k.rel_covariance);
  ASSERT_EQ(rk.cloud.size(), 2u);
  EXPECT_EQ(rk.cloud[1], k.cloud[1]);
  EXPECT_EQ(rk.intensity, (std::vector<float>{0, 0})) << "no intensity given: 0";
  k.intensity = {10, 20};
  EXPECT_EQ(glcm::fromLcm(glcm::toLcm(k)).intensity, k.intensity);
  const Keyframe pose_only = glcm::fromLcm(glcm::toLcm(k), glcm::KeyframeCloud::Skip);
  EXPECT_TRUE(pose_only.cloud.empty() && pose_only.intensity.empty());
  EXPECT_TRUE(pose_only.T_odom_body.isApprox(k.T_odom_body, 1e-12));
  EXPECT_EQ(pose_only.rel_covariance, k.rel_covariance);

  GravityMeasurement g;
  g.keyframe_id = 7;
  g.utime = e.utime;
  g.up_body = Eigen::Vector3d(0.1, -0.05, 1).normalized();
  g.sigma_rad = 2e-3;
  g.num_samples = 300;
  g.window_s = 3;
  g.gravity_norm_error = 0.02;
  g.specific_force_spread = 0.3;
  g.mean_angular_rate = 0.1;
  g.velocity_change_rate = 0.5;
  g.is_static = true;
  const auto gm = glcm::toLcm(g);
  EXPECT_DOUBLE_EQ(gm.weight, 1 / (2e-3 * 2e-3));
  const GravityMeasurement rg = glcm::fromLcm(overTheWire(gm));
  EXPECT_EQ(rg.up_body, g.up_body);
  EXPECT_EQ(rg.sigma_rad, g.sigma_rad);
  EXPECT_EQ(rg.num_samples, 300);
  EXPECT_EQ(rg.window_s, 3);
  EXPECT_EQ(rg.velocity_change_rate, 0.5);
  EXPECT_TRUE(rg.is_static);

  LoopClosure l;
  l.utime = e.utime;
  l.from_id = 3;
  l.to_id = 90;
  l.T_from_to = somePose(0.5);
  l.covariance = someCovariance();
  l.descriptor_distance = 0.21;
  l.fitness_m2 = 0.004;
  const LoopClosure rl = glcm::fromLcm(overTheWire(glcm::toLcm(l)));
  EXPECT_EQ(rl.from_id, 3);
  EXPECT_EQ(rl.to_id, 90);
  EXPECT_TRUE(rl.T_from_to.isApprox(l.T_from_to, 1e-12));
  EXPECT_EQ(rl.covariance, l.covariance);
  EXPECT_EQ(rl.descriptor_distance, 0.21);
  EXPECT_EQ(rl.fitness_m2, 0.004);

  MapMatch mm;
  mm.utime = e.utime;
  mm.keyframe_id = 14;
  mm.map_keyframe_id = 377;
  mm.T_map_prior = somePose(2.0);
  mm.T_prior_body = somePose(0.3);
  mm.covariance = someCovariance();
  mm.fitness_m2 = 0.03;
  mm.relocalising = true;
  mm.T_map_session = somePose(-1.5);
  const MapMatch rm = glcm::fromLcm(overTheWire(glcm::toLcm(mm)));
  EXPECT_EQ(rm.keyframe_id, 14);
  EXPECT_EQ(rm.map_keyframe_id, 377);
  EXPECT_TRUE(rm.T_map_prior.isApprox(mm.T_map_prior, 1e-12));
  EXPECT_TRUE(rm.T_prior_body.isApprox(mm.T_prior_body, 1e-12));
  EXPECT_TRUE(rm.T_map_session.isApprox(mm.T_map_session, 1e-12));
  EXPECT_EQ(rm.covariance, mm.covariance);
  EXPECT_EQ(rm.fitness_m2, 0.03);
  EXPECT_TRUE(rm.relocalising);

  KeyframePath p;
  p.utime = e.utime;
  p.poses = {{0, 10, somePose(0)}, {1, 20, somePose(1)}, {5, 30, somePose(3)}};
  const KeyframePath rp = glcm::fromLcm(overTheWire(glcm::toLcm(p)));
  EXPECT_EQ(rp.frame_id, "map");
  ASSERT_EQ(rp.poses.size(), 3u);
  EXPECT_EQ(rp.poses[2].id, 5);
  EXPECT_EQ(rp.poses[2].utime, 30);
  EXPECT_TRUE(rp.poses[2].T_map_body.isApprox(p.poses[2].T_map_body, 1e-12));

  const CorrectedPose c{e.utime, somePose(4), someCovariance()};
  const CorrectedPose rc = glcm::fromLcm(overTheWire(glcm::toLcm(c)));
  EXPECT_TRUE(rc.T_map_body.isApprox(c.T_map_body, 1e-12));
  EXPECT_EQ(rc.covariance, c.covariance);

  OctomapBinary o;
  o.utime = e.utime;
  o.resolution_m = 0.2;
  o.min_xyz << -1, -2, -3;
  o.max_xyz << 4, 5, 6;
  o.data = std::string("\x01\x00\x02tree", 7);
  const OctomapBinary ro = glcm::fromLcm(overTheWire(glcm::toLcm(o)));
  EXPECT_EQ(ro.resolution_m, 0.2);
  EXPECT_EQ(ro.min_xyz, o.min_xyz);
  EXPECT_EQ(ro.max_xyz, o.max_xyz);
  EXPECT_EQ(ro.data, o.data);

  ModuleStatus s;
  s.utime = 5;
  s.module = "graph";
  s.messages_in = 10;
  s.drops = 2;
  s.latency_p99_ms = 3.5;
  s.health = ModuleHealth::Warn;
  s.message = "a warning";
  s.values = {{"tilt_offset_x_rad", 1e-3}, {"keyframes", 42}};
  const ModuleStatus rs = glcm::fromLcm(overTheWire(glcm::toLcm(s)));
  EXPECT_EQ(rs.module, "graph");
  EXPECT_EQ(rs.drops, 2);
  EXPECT_EQ(rs.latency_p99_ms, 3.5);
  EXPECT_EQ(rs.health, ModuleHealth::Warn);
  EXPECT_EQ(rs.message, "a warning");
  EXPECT_EQ(rs.values, s.values);

  // The frozen status_t reads into the same type, without figures.
  gcslam::status_t v1{};
  v1.module = "odometry";
  v1.messages_in = 3;
  v1.health = gcslam::status_t::HEALTH_ERROR;
  const ModuleStatus r1 = glcm::fromLcm(overTheWire(v1));
  EXPECT_EQ(r1.module, "odometry");
  EXPECT_EQ(r1.messages_in, 3);
  EXPECT_EQ(r1.health, ModuleHealth::Error);
  EXPECT_TRUE(r1.values.empty());
}

TEST(LcmConvert, ContentChecksRefuseWithTheMessageAndTheReason) {
  const auto refusal = [](auto&& convert) -> std::string {
    try {
      convert();
    } catch (const glcm::InvalidMessage& e) {
      return e.what();
    }
    return "(accepted)";
  };
  const double nan = std::nan("");
  ImuSample imu;
  imu.utime = 1'700'000'000'000'000;
  imu.angular_velocity.x() = nan;
  EXPECT_EQ(refusal([&] { glcm::fromLcm(glcm::toLcm(imu)); }).rfind("IMU at 1700000000000000: ", 0), 0u);
  // An input reader that validates by itself gets the value as it is.
  EXPECT_TRUE(std::isnan(glcm::fromLcmUnchecked(glcm::toLcm(imu)).angular_velocity.x()));

  auto om = glcm::toLcm(OdometryEstimate{});
  om.q_wxyz[0] = nan;
  EXPECT_EQ(refusal([&] { glcm::fromLcm(om); }), "odometry at 0: non-finite pose");
  om = glcm::toLcm(OdometryEstimate{});
  om.health = 7;
  EXPECT_EQ(refusal([&] { glcm::fromLcm(om); }), "odometry at 0: health 7 out of range");

  Keyframe k;
  k.id = 4;
  k.cloud = {{1.0f, 2.0f, 3.0f}, {std::nanf(""), 0.0f, 0.0f}, {4.0f, 5.0f, 6.0f}};
  auto km = glcm::toLcm(k);
  const Keyframe rk = glcm::fromLcm(km);
  EXPECT_EQ(rk.cloud.size(), 2u) << "non-finite points are left out";
  km.position[2] = std::numeric_limits<double>::infinity();
  EXPECT_EQ(refusal([&] { glcm::fromLcm(km); }), "keyframe 4: non-finite pose");

  GravityMeasurement g;
  g.keyframe_id = 9;
  g.up_body = Eigen::Vector3d(0, 0, 1.1);
  g.sigma_rad = 1e-3;
  EXPECT_EQ(refusal([&] { glcm::fromLcm(glcm::toLcm(g)); }), "gravity of keyframe 9: not a unit up with a positive sigma");
  g.up_body = Eigen::Vector3d::UnitZ();
  g.sigma_rad = 0;
  EXPECT_NE(refusal([&] { glcm::fromLcm(glcm::toLcm(g)); }), "(accepted)");

  LoopClosure l;
  l.from_id = 1;
  l.to_id = 2;
  l.covariance(3, 3) = nan;
  EXPECT_EQ(refusal([&] { glcm::fromLcm(glcm::toLcm(l)); }), "loop 1 -> 2: non-finite");

  MapMatch mm;
  mm.keyframe_id = 5;
  mm.map_keyframe_id = 80;
  mm.T_map_prior.translation().x() = nan;
  EXPECT_EQ(refusal([&] { glcm::fromLcm(glcm::toLcm(mm)); }), "map match of keyframe 5 onto map keyframe 80: non-finite");

  KeyframePath p;
  p.utime = 11;
  p.poses = {{0, 1, Eigen::Isometry3d::Identity()}, {3, 2, Eigen::Isometry3d::Identity()}};
  auto pm = glcm::toLcm(p);
  pm.position[1][0] = nan;
  EXPECT_EQ(refusal([&] { glcm::fromLcm(pm); }), "path at 11: non-finite pose of keyframe 3");

  OctomapBinary o;
  o.resolution_m = 0;
  EXPECT_NE(refusal([&] { glcm::fromLcm(glcm::toLcm(o)); }).find("bad resolution"), std::string::npos);

  auto sm = glcm::toLcm(ModuleStatus{});
  sm.module = "x";
  sm.health = 3;
  EXPECT_EQ(refusal([&] { glcm::fromLcm(sm); }), "status of x: health 3 out of range");
}

TEST(LcmConvert, AScanCanBeThinnedOnItsWayOut) {
  LidarScan s;
  s.utime = 1'700'000'000'000'000;
  for (int i = 0; i < 1000; ++i) s.points.push_back({1.0f * i, 0, 0, 0, 0, 0});
  const auto m = glcm::toLcm(s);
  const LidarScan thin = glcm::fromLcm(m, 300);  // every 4th point: the smallest stride within 300
  ASSERT_EQ(thin.points.size(), 250u);
  EXPECT_EQ(thin.points[1].x, 4.0f);
  EXPECT_EQ(glcm::fromLcm(m).points.size(), 1000u);
}
