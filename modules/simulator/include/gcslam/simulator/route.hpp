#pragma once
// Routes (2D centrelines) and the motion along them: speed profile, terrain-following
// attitude, walking motion, sampled into the ground-truth spline.
#include <Eigen/Core>
#include <string>
#include <vector>

#include "gcslam/simulator/trajectory.hpp"
#include "gcslam/simulator/world.hpp"

namespace gcslam::sim {

struct RouteParams {
  std::string shape = "loop";  ///< loop (closed, star-shaped), meander (open), streets, demo
  double length_m = 3100;      ///< target length [m]
  double extent_x = 940, extent_y = 440;  ///< [m] the route stays inside this box
  double speed_min = 1.0, speed_max = 3.0;  ///< [m/s]
  double accel_max = 0.5;      ///< [m/s^2] along the route
  double lateral_accel_max = 1.0;  ///< [m/s^2] in turns
  double static_start_s = 3.0, static_end_s = 2.0;  ///< [s] standing still at both ends
  double body_height = 0.8;    ///< [m] IMU above the ground
  bool walking = false;        ///< handheld: bob, sway and their attitude oscillations
  double step_frequency_hz = 1.8, bob_m = 0.03, sway_m = 0.03;
  double bob_pitch_deg = 1.5, sway_roll_deg = 2.0;
};

/// A polyline centreline sampled every 0.25 m, with arc length.
struct Route {
  std::vector<Eigen::Vector2d> points;
  std::vector<double> s;  ///< [m] arc length at each point
  bool closed = false;
  double length() const { return s.empty() ? 0 : s.back(); }
  /// At arc length q [m] from the start (wrapped on a closed route).
  Eigen::Vector2d at(double q) const;
  double heading(double q) const;    ///< [rad] of the tangent
  double curvature(double q) const;  ///< [1/m]
};

Route makeRoute(const RouteParams& p);

/// Samples the motion along the route every `dt` seconds (static ends, speed profile,
/// attitude from the terrain) and fits the ground-truth spline.
SplineTrajectory makeTrajectory(const Route& r, const RouteParams& p, const Terrain& terrain,
                                uint32_t seed, double dt = 0.05);

}  // namespace gcslam::sim
