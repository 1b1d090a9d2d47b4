#pragma once
// The continuous ground-truth trajectory: a uniform cubic B-spline in time over position and
// ZYX Euler angles (yaw unwrapped). It is C2, so the IMU can be its exact derivative: angular
// rate from the Euler rates, specific force from the second derivative of position.
#include <Eigen/Geometry>
#include <vector>

namespace gcslam::sim {

/// One sample of the construction the spline is fitted through: T_world_body at time t.
struct PoseSample {
  double t = 0;                                      ///< [s]
  Eigen::Vector3d p = Eigen::Vector3d::Zero();       ///< [m] world (ENU, z up)
  Eigen::Vector3d ypr = Eigen::Vector3d::Zero();     ///< [rad] yaw (unwrapped), pitch, roll
};

/// The state of the body at one instant.
struct BodyState {
  Eigen::Isometry3d T_world_body = Eigen::Isometry3d::Identity();
  Eigen::Vector3d v_world = Eigen::Vector3d::Zero();      ///< [m/s]
  Eigen::Vector3d a_world = Eigen::Vector3d::Zero();      ///< [m/s^2]
  Eigen::Vector3d omega_body = Eigen::Vector3d::Zero();   ///< [rad/s]
};

class SplineTrajectory {
 public:
  /// Control points are the samples themselves (the spline approximates them); samples must be
  /// uniform in time with spacing `dt`. Throws std::invalid_argument for fewer than 4.
  SplineTrajectory(const std::vector<PoseSample>& samples, double dt);
  /// Valid for t in [startTime(), endTime()].
  BodyState at(double t) const;
  Eigen::Isometry3d pose(double t) const;
  double startTime() const { return t0_; }
  double endTime() const { return t0_ + (n_ - 3) * dt_; }

 private:
  void basis(double t, int& j, double b[4], double db[4], double ddb[4]) const;
  std::vector<Eigen::Matrix<double, 6, 1>> c_;  ///< x y z yaw pitch roll
  double t0_, dt_;
  int n_;
};

/// Body angular rate from ZYX Euler angles and their rates.
Eigen::Vector3d eulerRatesToBody(const Eigen::Vector3d& ypr, const Eigen::Vector3d& ypr_dot);

}  // namespace gcslam::sim
