#include "gcslam/odometry/preintegration.hpp"

#include <cmath>

namespace gcslam::odometry {

Preintegration::Preintegration(const Eigen::Vector3d& gyro_bias, const Eigen::Vector3d& accel_bias, const ImuNoise& noise)
    : bg_(gyro_bias), ba_(accel_bias), noise_(noise) {}

void Preintegration::integrate(const Eigen::Vector3d& gyro, const Eigen::Vector3d& accel, double dt) {
  if (dt <= 0) return;
  const Eigen::Vector3d w = gyro - bg_, a = accel - ba_;
  const Eigen::Matrix3d dRk = expSO3(w * dt);
  const Eigen::Matrix3d Jr = rightJacobianSO3(w * dt);
  const Eigen::Matrix3d A = skew(a);
  // Noise propagation (Forster eq. (62)): state (dR, dV, dP).
  Eigen::Matrix<double, 9, 9> F = Eigen::Matrix<double, 9, 9>::Identity();
  F.block<3, 3>(0, 0) = dRk.transpose();
  F.block<3, 3>(3, 0) = -dR_ * A * dt;
  F.block<3, 3>(6, 0) = -0.5 * dR_ * A * dt * dt;
  F.block<3, 3>(6, 3) = Eigen::Matrix3d::Identity() * dt;
  Eigen::Matrix<double, 9, 6> G = Eigen::Matrix<double, 9, 6>::Zero();
  G.block<3, 3>(0, 0) = Jr * dt;
  G.block<3, 3>(3, 3) = dR_ * dt;
  G.block<3, 3>(6, 3) = 0.5 * dR_ * dt * dt;
  Eigen::Matrix<double, 6, 6> Q = Eigen::Matrix<double, 6, 6>::Zero();
  // Discrete noise of one sample: density^2 / dt.
  Q.block<3, 3>(0, 0) = Eigen::Matrix3d::Identity() * noise_.gyro * noise_.gyro / dt;
  Q.block<3, 3>(3, 3) = Eigen::Matrix3d::Identity() * noise_.accel * noise_.accel / dt;
  cov_ = F * cov_ * F.transpose() + G * Q * G.transpose();
  // Bias Jacobians (Forster appendix B), before the increments are updated.
  dP_dba_ += dV_dba_ * dt - 0.5 * dR_ * dt * dt;
  dP_dbg_ += dV_dbg_ * dt - 0.5 * dR_ * A * dR_dbg_ * dt * dt;
  dV_dba_ -= dR_ * dt;
  dV_dbg_ -= dR_ * A * dR_dbg_ * dt;
  dR_dbg_ = dRk.transpose() * dR_dbg_ - Jr * dt;
  // Increments (Forster eqs. (33)-(35)).
  dP_ += dV_ * dt + 0.5 * dR_ * a * dt * dt;
  dV_ += dR_ * a * dt;
  dR_ = dR_ * dRk;
  dt_ += dt;
}

void Preintegration::predict(const Eigen::Matrix3d& R_i, const Eigen::Vector3d& v_i,
                             const Eigen::Vector3d& p_i, double gravity, Eigen::Matrix3d* R_j,
                             Eigen::Vector3d* v_j, Eigen::Vector3d* p_j) const {
  const Eigen::Vector3d g(0, 0, -gravity);
  *R_j = R_i * dR_;
  *v_j = v_i + g * dt_ + R_i * dV_;
  *p_j = p_i + v_i * dt_ + 0.5 * g * dt_ * dt_ + R_i * dP_;
}

Eigen::Matrix3d Preintegration::deltaR(const Eigen::Vector3d& bg) const {
  return dR_ * expSO3(dR_dbg_ * (bg - bg_));
}
Eigen::Vector3d Preintegration::deltaV(const Eigen::Vector3d& bg, const Eigen::Vector3d& ba) const {
  return dV_ + dV_dbg_ * (bg - bg_) + dV_dba_ * (ba - ba_);
}
Eigen::Vector3d Preintegration::deltaP(const Eigen::Vector3d& bg, const Eigen::Vector3d& ba) const {
  return dP_ + dP_dbg_ * (bg - bg_) + dP_dba_ * (ba - ba_);
}

}  // namespace gcslam::odometry
