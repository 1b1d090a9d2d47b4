#include "gcslam/common/so3.hpp"

#include <algorithm>
#include <cmath>

namespace gcslam {

namespace {
constexpr double kExpFirstOrderBelowRad = 1e-10;     ///< [rad] Exp(w) = I + [w]x below this
constexpr double kJacobianFirstOrderBelowRad = 1e-6; ///< [rad] J_r(w) = I - [w]x / 2 below this
}  // namespace

Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d S;
  S << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return S;
}

Eigen::Matrix3d expSO3(const Eigen::Vector3d& w) {
  const double a = w.norm();
  if (a < kExpFirstOrderBelowRad) return Eigen::Matrix3d::Identity() + skew(w);
  return Eigen::AngleAxisd(a, w / a).toRotationMatrix();
}

Eigen::Vector3d logSO3(const Eigen::Matrix3d& R) {
  const Eigen::AngleAxisd aa(R);
  return aa.angle() * aa.axis();
}

Eigen::Matrix3d rightJacobianSO3(const Eigen::Vector3d& w) {
  const double a = w.norm();
  if (a < kJacobianFirstOrderBelowRad) return Eigen::Matrix3d::Identity() - 0.5 * skew(w);
  const Eigen::Matrix3d W = skew(w);
  return Eigen::Matrix3d::Identity() - (1 - std::cos(a)) / (a * a) * W + (a - std::sin(a)) / (a * a * a) * W * W;
}

Eigen::Matrix3d rotationYpr(double yaw, double pitch, double roll) {
  return (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

double rotationAngle(const Eigen::Matrix3d& R) {
  const double c = std::clamp((R.trace() - 1.0) / 2.0, -1.0, 1.0);
  return std::acos(c);
}

}  // namespace gcslam
