#pragma once
// A synthetic keyframe route with known truth, for the graph's tests and bench_graph: a ground
// vehicle on rolling hills, a keyframe every `step_m`, turning as `yaw_rate` says; odometry
// that drifts (a pitch error per metre, white noise); gravity measurements with a body-fixed
// tilt offset; GPS fixes in a yawed, shifted ENU frame; loop closures where the route comes
// back within `loop_radius_m`.
#include <Eigen/Geometry>
#include <cmath>
#include <functional>
#include <random>
#include <vector>

#include "gcslam/common/so3.hpp"
#include "gcslam/graph/graph.hpp"

namespace gcslam::graph::testing {

struct RouteOptions {
  int keyframes = 500;
  double step_m = 1.0;
  /// [rad/m] heading change per metre at distance s along the route.
  std::function<double(double)> yaw_rate = [](double s) { return 0.02 * std::sin(s / 40.0); };
  double hill_amplitude_m = 3.0, hill_wavelength_m = 200.0;
  double odometry_sigma_m = 0.005, odometry_sigma_rad = 2e-4;  ///< white, per keyframe
  double pitch_drift_rad_per_m = 2e-5;                         ///< systematic, odometry
  double gravity_sigma_rad = 1e-3;
  Eigen::Vector2d tilt_offset = Eigen::Vector2d::Zero();       ///< [rad] body-fixed, in the measured up
  int gps_every = 0;                                           ///< keyframes between fixes; 0 = none
  double gps_sigma_m = 0.05;
  double enu_yaw_rad = 0.8;
  Eigen::Vector3d enu_offset = Eigen::Vector3d(120, -40, 3);
  double loop_radius_m = 0;  ///< 0 = no loops
  int loop_min_separation = 100;  ///< keyframes between the two ends of a loop
  uint32_t seed = 1;
};

struct Route {
  std::vector<Eigen::Isometry3d> truth;
  NewValues values;                 ///< the keyframes (odometry), in order
  std::vector<GravityMeasurement> gravity;   ///< one per keyframe
  std::vector<GpsIn> gps;
  std::vector<LoopClosure> loops;
};

inline Route makeRoute(const RouteOptions& o) {
  std::mt19937 rng(o.seed);
  std::normal_distribution<double> n(0, 1);
  auto noise3 = [&](double s) { return Eigen::Vector3d(s * n(rng), s * n(rng), s * n(rng)); };
  Route r;
  // Truth: heading integrated from the yaw rate, height from the hills, pitch from the slope.
  double yaw = 0, x = 0, y = 0;
  auto height = [&](double px, double py) {
    return o.hill_amplitude_m * std::sin(2 * M_PI * px / o.hill_wavelength_m) *
           std::cos(2 * M_PI * py / (1.7 * o.hill_wavelength_m));
  };
  for (int k = 0; k < o.keyframes; ++k) {
    const double s = k * o.step_m;
    const double z = height(x, y);
    const double dx = std::cos(yaw), dy = std::sin(yaw), h = 0.01;
    const double slope = (height(x + h * dx, y + h * dy) - z) / h;
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = rotationYpr(yaw, -std::atan(slope), 0.01 * std::sin(s / 25.0));
    T.translation() = Eigen::Vector3d(x, y, z);
    r.truth.push_back(T);
    yaw += o.yaw_rate(s) * o.step_m;
    x += o.step_m * std::cos(yaw);
    y += o.step_m * std::sin(yaw);
  }
  // Odometry: the true relative motion with noise and a pitch drift.
  Eigen::Isometry3d T_odom = r.truth.front();
  for (int k = 0; k < o.keyframes; ++k) {
    if (k > 0) {
      Eigen::Isometry3d E = Eigen::Isometry3d::Identity();
      E.linear() = expSO3(noise3(o.odometry_sigma_rad) + Eigen::Vector3d(0, o.pitch_drift_rad_per_m * o.step_m, 0));
      E.translation() = noise3(o.odometry_sigma_m);
      T_odom = T_odom * (r.truth[k - 1].inverse() * r.truth[k]) * E;
    }
    Keyframe kf;
    kf.id = k;
    kf.utime = 1'000'000 + 100'000LL * k;
    kf.T_odom_body = T_odom;
    kf.rel_covariance.setZero();
    kf.rel_covariance.diagonal().head<3>().setConstant(o.odometry_sigma_m * o.odometry_sigma_m);
    kf.rel_covariance.diagonal().tail<3>().setConstant(o.odometry_sigma_rad * o.odometry_sigma_rad);
    r.values.keyframes.push_back(kf);
    // Gravity: the true up, seen through the tilt offset, with noise.
    const Eigen::Vector3d up = r.truth[k].linear().transpose() * Eigen::Vector3d::UnitZ();
    const Eigen::Matrix3d R_off = expSO3(Eigen::Vector3d(o.tilt_offset.x(), o.tilt_offset.y(), 0));
    GravityMeasurement g;
    g.keyframe_id = k;
    g.up_body = (expSO3(noise3(o.gravity_sigma_rad / std::sqrt(2.0))) * R_off.transpose() * up).normalized();
    g.sigma_rad = o.gravity_sigma_rad;
    r.gravity.push_back(g);
    if (o.gps_every > 0 && k % o.gps_every == 0) {
      GpsIn f;
      f.utime = kf.utime;
      f.keyframe_id = k;
      f.fix = FixType::Fixed;
      f.cov_enu = Eigen::Matrix3d::Identity() * o.gps_sigma_m * o.gps_sigma_m;
      const Eigen::Vector3d p = r.truth[k].translation();
      const double c = std::cos(o.enu_yaw_rad), s = std::sin(o.enu_yaw_rad);
      f.p_enu = Eigen::Vector3d(c * p.x() - s * p.y(), s * p.x() + c * p.y(), p.z()) + o.enu_offset + noise3(o.gps_sigma_m);
      r.gps.push_back(f);
    }
  }
  // Loops: each keyframe with the nearest far-apart earlier one within the radius.
  if (o.loop_radius_m > 0) {
    for (int b = o.loop_min_separation; b < o.keyframes; b += 5) {
      int best = -1;
      double best_d = o.loop_radius_m;
      for (int a = 0; a + o.loop_min_separation <= b; ++a) {
        const double d = (r.truth[a].translation() - r.truth[b].translation()).norm();
        if (d < best_d) {
          best_d = d;
          best = a;
        }
      }
      if (best < 0) continue;
      LoopClosure l;
      l.from_id = best;
      l.to_id = b;
      Eigen::Isometry3d E = Eigen::Isometry3d::Identity();
      E.linear() = expSO3(noise3(1e-3));
      E.translation() = noise3(0.02);
      l.T_from_to = r.truth[best].inverse() * r.truth[b] * E;
      l.covariance.setZero();
      l.covariance.diagonal() << 4e-4, 4e-4, 4e-4, 1e-6, 1e-6, 1e-6;
      r.loops.push_back(l);
    }
  }
  return r;
}

/// Feeds the route to the graph one keyframe per update, as a robot would: the gravity of
/// keyframe k with it, GPS and loops once both their keyframes exist.
enum class GravityFactors { Off, On };
inline std::vector<UpdateResult> feed(PoseGraph& g, const Route& r, GravityFactors gravity = GravityFactors::On) {
  std::vector<UpdateResult> out;
  size_t gps = 0;
  std::vector<std::vector<LoopClosure>> loops_at(r.values.keyframes.size());
  for (const auto& l : r.loops) loops_at[std::max(l.from_id, l.to_id)].push_back(l);
  for (size_t k = 0; k < r.values.keyframes.size(); ++k) {
    NewValues v;
    v.keyframes.push_back(r.values.keyframes[k]);
    NewFactors f;
    if (gravity == GravityFactors::On) f.gravity.push_back(r.gravity[k]);
    while (gps < r.gps.size() && r.gps[gps].keyframe_id <= static_cast<int64_t>(k)) f.gps.push_back(r.gps[gps++]);
    f.loops = loops_at[k];
    out.push_back(g.update(f, v));
  }
  return out;
}

}  // namespace gcslam::graph::testing
