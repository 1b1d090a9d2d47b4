// The gravity extractor against the simulator's truth (moving and static) and against the
// OXTS attitude of a real KITTI drive (10 Hz IMU).
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <map>
#include <random>

#include "data_dir.hpp"
#include "gcslam/common/so3.hpp"
#include "gcslam/common/time.hpp"
#include "gcslam/gravity/gravity.hpp"
#include "gcslam/io/kitti.hpp"
#include "gcslam/odometry/odometry.hpp"
#include "gcslam/simulator/simulator.hpp"

using namespace gcslam;

namespace {

constexpr double kDeg = M_PI / 180;

struct Errors {
  std::vector<double> moving_deg, static_deg;
  std::vector<gravity::Measurement> all;
  std::vector<double> normalised;  ///< error / the window's sigma
  int rejected = 0;
  double worst(const std::vector<double>& v) const { return v.empty() ? 0 : *std::max_element(v.begin(), v.end()); }
  double percentile(std::vector<double> v, double p) const {
    if (v.empty()) return 0;
    std::sort(v.begin(), v.end());
    return v[std::min(v.size() - 1, static_cast<size_t>(p / 100 * v.size()))];
  }
};

/// Feeds the extractor the events of `src` with odometry poses from `poseAt` at every scan and
/// a keyframe every `keyframe_m` of travel; compares each measurement with `trueUp(utime)`.
template <class PoseAt, class TrueUp>
Errors run(io::EventSource& src, const gravity::Params& p, PoseAt poseAt, TrueUp trueUp, double keyframe_m) {
  gravity::Extractor ex(p);
  Errors e;
  auto take = [&](const gravity::Output& out) {
    e.rejected += static_cast<int>(out.rejections.size());
    for (const auto& m : out.measurements) {
      const double err = std::acos(std::clamp(m.up_body.dot(trueUp(m.utime)), -1.0, 1.0)) / kDeg;
      (m.is_static ? e.static_deg : e.moving_deg).push_back(err);
      e.normalised.push_back(err * kDeg / m.window_sigma_rad);
      e.all.push_back(m);
    }
  };
  std::optional<Eigen::Vector3d> last_kf;
  int64_t next_id = 0, last_kf_utime = 0;
  while (auto ev = src.next()) {
    if (auto* imu = std::get_if<ImuSample>(&*ev)) take(ex.addImu(*imu));
    if (auto* s = std::get_if<LidarScan>(&*ev)) {
      const auto pose = poseAt(s->utime);
      if (!pose) continue;
      take(ex.addOdometry({s->utime, *pose}));
      // As the odometry does: every keyframe_m of travel, and every 2 s.
      if (!last_kf || (pose->translation() - *last_kf).norm() > keyframe_m || s->utime - last_kf_utime > 2'000'000) {
        last_kf = pose->translation();
        last_kf_utime = s->utime;
        take(ex.addKeyframe(next_id++, s->utime));
      }
    }
  }
  take(ex.flush());
  return e;
}

sim::ScenarioParams demoWithoutBiases() {
  auto sp = sim::ScenarioParams::preset("demo");
  sp.duration_s = 40;
  // Noise and the gyro's errors on; the accelerometer's body-fixed errors off: they tilt the
  // measured up in the body frame, which is the graph's tilt-offset block's to absorb.
  sp.imu.accel_turn_on_bias = sp.imu.accel_bias_rw = sp.imu.accel_scale_error = 0;
  return sp;
}


Eigen::Vector3d trueUpAt(const sim::SplineTrajectory& traj, const sim::ScenarioParams& sp, int64_t utime) {
  return traj.pose(utimeToSeconds(utime - sp.start_utime)).linear().transpose() * Eigen::Vector3d::UnitZ();
}

void print(const char* what, const Errors& e) {
  std::printf("%s: %zu moving windows (worst %.3f deg, p95 %.3f, median %.3f), %zu static (worst %.3f deg), %d rejected; "
              "error within 2 sigma in %.0f %% of the windows\n",
              what, e.moving_deg.size(), e.worst(e.moving_deg), e.percentile(e.moving_deg, 95),
              e.percentile(e.moving_deg, 50), e.static_deg.size(), e.worst(e.static_deg), e.rejected,
              100.0 * std::count_if(e.normalised.begin(), e.normalised.end(), [](double x) { return x < 2; }) /
                  std::max<size_t>(1, e.normalised.size()));
}

/// Our odometry (default parameters) over every event of a source: its pose at each output's time.
template <class Source>
std::map<int64_t, Eigen::Isometry3d> odometryPoses(Source& source) {
  std::map<int64_t, Eigen::Isometry3d> odo;
  odometry::Odometry core{odometry::Params{}};
  auto keep = [&](const std::vector<odometry::Result>& rs) {
    for (const auto& r : rs) odo[r.utime] = r.T_odom_body;
  };
  while (auto ev = source.next()) {
    if (auto* imu = std::get_if<ImuSample>(&*ev)) keep(core.addImu(*imu));
    else if (auto* sc = std::get_if<LidarScan>(&*ev)) keep(core.addScan(*sc));
    else if (auto* w = std::get_if<WheelOdom>(&*ev)) keep(core.addWheel(*w));
  }
  keep(core.flush());
  return odo;
}

}  // namespace

TEST(Gravity, MovingPlatformWithTrueOdometryPlusNoise) {
  // The demo route (1.5-2.5 m/s, accelerating, turning, on hills, a gyro bias of 0.2 deg/s per
  // axis); odometry = the true poses with 5 mm and 0.2 mrad of noise per scan.
  const auto sp = demoWithoutBiases();
  sim::Simulator s(sp);
  const auto& traj = s.trajectory();
  std::mt19937 rng(3);
  std::normal_distribution<double> n(0, 1);
  auto poseAt = [&](int64_t utime) -> std::optional<Eigen::Isometry3d> {
    Eigen::Isometry3d T = traj.pose(utimeToSeconds(utime - sp.start_utime));
    T.translation() += 0.005 * Eigen::Vector3d(n(rng), n(rng), n(rng));
    T.linear() = T.linear() * expSO3(2e-4 * Eigen::Vector3d(n(rng), n(rng), n(rng)));
    return T;
  };
  const Errors e = run(s, gravity::Params{}, poseAt, [&](int64_t u) { return trueUpAt(traj, sp, u); }, 1.0);
  print("demo, true odometry + noise", e);
  // Measured: worst 0.057 deg moving, 0.008 deg in the static window at the start; the error
  // within twice the window's sigma in 98 % of the windows.
  ASSERT_GT(e.moving_deg.size(), 55u);
  EXPECT_LT(e.worst(e.moving_deg), 0.075);
  EXPECT_EQ(e.static_deg.size(), 1u);
  EXPECT_LT(e.worst(e.static_deg), 0.02);
}

TEST(Gravity, MovingPlatformWithOurOdometry) {
  // The same route through our own LiDAR-inertial odometry, whose attitude swings by up to 1.5
  // deg in the first seconds of motion: the window's rotation comes from the gyro, so only its
  // positions enter.
  const auto sp = demoWithoutBiases();
  sim::Simulator truth(sp);
  const auto& traj = truth.trajectory();
  sim::Simulator for_odometry(sp);
  const std::map<int64_t, Eigen::Isometry3d> odo = odometryPoses(for_odometry);
  sim::Simulator s(sp);
  auto poseAt = [&](int64_t utime) -> std::optional<Eigen::Isometry3d> {
    auto it = odo.find(utime);
    if (it == odo.end()) return std::nullopt;
    return it->second;
  };
  const Errors e = run(s, gravity::Params{}, poseAt, [&](int64_t u) { return trueUpAt(traj, sp, u); }, 1.0);
  print("demo, our odometry", e);
  // Measured: worst 0.151 deg, median 0.031 deg (0.47 deg worst with 2 s windows); error within
  // twice the sigma in 77 % of the windows (the odometry's errors are not white).
  ASSERT_GT(e.moving_deg.size(), 55u);
  EXPECT_LT(e.worst(e.moving_deg), 0.2);
  EXPECT_LT(e.percentile(e.moving_deg, 50), 0.045);
}

TEST(Gravity, StaticTiltedPlatform) {
  // At rest for 30 s, rolled 4 deg and pitched -3 deg, the IMU with its noise and gyro bias:
  // every window static, the up within 0.05 deg, the gyro bias read from the mean rate.
  std::vector<sim::PoseSample> samples;
  for (int k = 0; k < 700; ++k) {
    sim::PoseSample p;
    p.t = 0.05 * k;
    p.p = Eigen::Vector3d(3, -2, 1);
    p.ypr = Eigen::Vector3d(0.7, -3 * kDeg, 4 * kDeg);
    samples.push_back(p);
  }
  const sim::SplineTrajectory traj(samples, 0.05);
  sim::ImuParams ip;
  ip.accel_turn_on_bias = ip.accel_bias_rw = ip.accel_scale_error = 0;
  sim::ImuSim imu(ip, 11);
  gravity::Extractor ex{gravity::Params{}};
  std::vector<double> errs;
  int static_windows = 0;
  const int64_t t0 = 1'700'000'000'000'000;
  std::mt19937 rng(5);
  std::normal_distribution<double> n(0, 1);
  const Eigen::Vector3d up_true = traj.pose(1.0).linear().transpose() * Eigen::Vector3d::UnitZ();
  auto take = [&](const gravity::Output& out) {
    for (const auto& m : out.measurements) {
      errs.push_back(std::acos(std::clamp(m.up_body.dot(up_true), -1.0, 1.0)) / kDeg);
      static_windows += m.is_static;
    }
  };
  for (int k = 0; k < 200 * 30; ++k) {
    const double t = 0.1 + k / 200.0;
    take(ex.addImu(imu.sample(traj, t, t0)));
    if (k % 20 == 0) {
      Eigen::Isometry3d T = traj.pose(t);
      T.translation() += 0.002 * Eigen::Vector3d(n(rng), n(rng), n(rng));
      take(ex.addOdometry({t0 + secondsToUtime(t), T}));
      if (k % 400 == 0) take(ex.addKeyframe(k / 400, t0 + secondsToUtime(t)));
    }
  }
  take(ex.flush());
  std::printf("static: %zu windows, %d static, worst %.4f deg; gyro bias estimate %.5f %.5f %.5f rad/s\n",
              errs.size(), static_windows, *std::max_element(errs.begin(), errs.end()), ex.gyroBias().x(),
              ex.gyroBias().y(), ex.gyroBias().z());
  // Measured: 14 windows, all static, worst 0.004 deg.
  ASSERT_GE(errs.size(), 14u);
  EXPECT_EQ(static_windows, static_cast<int>(errs.size()));
  EXPECT_LT(*std::max_element(errs.begin(), errs.end()), 0.02);
}

TEST(Gravity, KittiDrive0013AgainstTheOxtsAttitude) {
  // Real data, KITTI's 10 Hz OXTS: a few samples per keyframe. The OXTS INS attitude (its own
  // GPS-aided filter, 0.03 deg roll and pitch per its datasheet) is the reference for the up;
  // the odometry of this project gives the poses.
  const auto drive = testdata::kittiDrive0013();
  GCSLAM_REQUIRE_DATA(drive);
  io::KittiSource src(drive);
  io::KittiSource for_odometry(drive);
  const std::map<int64_t, Eigen::Isometry3d> odo = odometryPoses(for_odometry);
  std::map<int64_t, Eigen::Vector3d> oxts_up;
  const auto& d = src.drive();
  for (size_t i = 0; i < d.oxts().size(); ++i)
    oxts_up[d.oxts()[i].utime] = d.oxts()[i].attitude().transpose() * Eigen::Vector3d::UnitZ();
  auto upAt = [&](int64_t utime) {
    // The OXTS records nearest in time on either side, interpolated.
    auto b = oxts_up.lower_bound(utime);
    if (b == oxts_up.begin()) return b->second;
    if (b == oxts_up.end()) return std::prev(b)->second;
    auto a = std::prev(b);
    const double f = static_cast<double>(utime - a->first) / static_cast<double>(b->first - a->first);
    return Eigen::Vector3d(((1 - f) * a->second + f * b->second).normalized());
  };
  auto poseAt = [&](int64_t utime) -> std::optional<Eigen::Isometry3d> {
    auto it = odo.find(utime);
    if (it == odo.end()) return std::nullopt;
    return it->second;
  };
  const Errors e = run(src, gravity::Params{}, poseAt, upAt, 2.0);
  print("KITTI 0013, our odometry, OXTS attitude as reference", e);
  // Measured: median 0.163 deg, p95 0.40 deg (the first windows, shorter than a second, up to
  // 1.5 deg with a sigma of 1.2 deg); error within twice the sigma in 84 % of the windows. Part
  // of it is the reference's: the drive's OXTS and LiDAR disagree by about 3 mrad in pitch.
  ASSERT_GT(e.moving_deg.size(), 50u);
  EXPECT_LT(e.percentile(e.moving_deg, 50), 0.2);
  EXPECT_LT(e.percentile(e.moving_deg, 95), 0.45);
}
