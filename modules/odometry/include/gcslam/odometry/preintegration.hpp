#pragma once
// IMU pre-integration on the manifold between two times (Forster et al., "On-Manifold
// Preintegration for Real-Time Visual-Inertial Odometry", T-RO 2017): the relative rotation,
// velocity and position increments in the first body frame, their covariance and their
// Jacobians with respect to the gyro and accelerometer biases.
#include <Eigen/Core>
#include <Eigen/Geometry>

#include "gcslam/common/so3.hpp"

namespace gcslam::odometry {

struct ImuNoise {
  double gyro = 1.2e-4;    ///< [rad/s/sqrt(Hz)] white noise density
  double accel = 6e-4;     ///< [m/s^2/sqrt(Hz)]
};

class Preintegration {
 public:
  Preintegration(const Eigen::Vector3d& gyro_bias, const Eigen::Vector3d& accel_bias,
                 const ImuNoise& noise = {});
  /// Adds one interval of length dt with the measurements held over it (midpoint values give
  /// second-order accuracy). Forster eqs. (33)-(35) and (62)-(63).
  void integrate(const Eigen::Vector3d& gyro, const Eigen::Vector3d& accel, double dt);

  /// The state at the end, from the state at the start (world frame, gravity g along -z).
  void predict(const Eigen::Matrix3d& R_i, const Eigen::Vector3d& v_i, const Eigen::Vector3d& p_i,
               double gravity, Eigen::Matrix3d* R_j, Eigen::Vector3d* v_j, Eigen::Vector3d* p_j) const;

  /// Increments corrected to first order for new biases (Forster eq. (44)).
  Eigen::Matrix3d deltaR(const Eigen::Vector3d& bg) const;
  Eigen::Vector3d deltaV(const Eigen::Vector3d& bg, const Eigen::Vector3d& ba) const;
  Eigen::Vector3d deltaP(const Eigen::Vector3d& bg, const Eigen::Vector3d& ba) const;

  double dt() const { return dt_; }
  const Eigen::Matrix3d& dR() const { return dR_; }
  const Eigen::Vector3d& dV() const { return dV_; }
  const Eigen::Vector3d& dP() const { return dP_; }
  /// d Log(dR) / d bg: dR(bg_ + d) ~ dR Exp(dRdBg d).
  const Eigen::Matrix3d& dRdBg() const { return dR_dbg_; }
  /// Covariance of (dR [rad], dV [m/s], dP [m]), 9x9.
  const Eigen::Matrix<double, 9, 9>& covariance() const { return cov_; }

 private:
  Eigen::Vector3d bg_, ba_;
  ImuNoise noise_;
  double dt_ = 0;
  Eigen::Matrix3d dR_ = Eigen::Matrix3d::Identity();
  Eigen::Vector3d dV_ = Eigen::Vector3d::Zero(), dP_ = Eigen::Vector3d::Zero();
  Eigen::Matrix<double, 9, 9> cov_ = Eigen::Matrix<double, 9, 9>::Zero();
  Eigen::Matrix3d dR_dbg_ = Eigen::Matrix3d::Zero(), dV_dbg_ = Eigen::Matrix3d::Zero(),
                  dV_dba_ = Eigen::Matrix3d::Zero(), dP_dbg_ = Eigen::Matrix3d::Zero(),
                  dP_dba_ = Eigen::Matrix3d::Zero();
};

}  // namespace gcslam::odometry
