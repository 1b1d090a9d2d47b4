#pragma once
// Pose prediction as a small nonlinear least-squares problem (Ceres): the IMU pre-integration
// between the previous scan and this one, the wheel odometry's body velocity at this scan, and
// a prior on the previous velocity. Without wheel odometry its solution is the pre-integration's
// closed-form prediction; with it, the velocity (and so the position) follows the wheels where
// they are more certain than the integrated accelerometer.
#include <Eigen/Geometry>
#include <optional>

#include "gcslam/odometry/preintegration.hpp"

namespace gcslam::odometry {

struct WheelVelocity {
  Eigen::Vector3d v_body = Eigen::Vector3d::Zero();           ///< [m/s] at the scan's time
  Eigen::Vector3d sigma = Eigen::Vector3d(0.05, 0.05, 0.05);  ///< [m/s] per axis
};

struct PredictionResult {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  ///< R_odom_body at this scan
  Eigen::Vector3d p = Eigen::Vector3d::Zero(), v = Eigen::Vector3d::Zero();  ///< [m], [m/s] odom frame
  bool used_wheel = false;
  int iterations = 0;
};

/// `v_prior_sigma` [m/s]: uncertainty of the previous velocity estimate.
PredictionResult predictState(const Eigen::Matrix3d& R_i, const Eigen::Vector3d& p_i,
                              const Eigen::Vector3d& v_i, const Preintegration& pre, double gravity,
                              const std::optional<WheelVelocity>& wheel, double v_prior_sigma = 0.2);

}  // namespace gcslam::odometry
