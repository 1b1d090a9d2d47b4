#include "gcslam/common/se3.hpp"

#include <sstream>

#include <stdexcept>

#include <mrpt/math/CMatrixFixed.h>
#include <mrpt/poses/CPose3D.h>

#include <cmath>

namespace gcslam {

Eigen::Isometry3d toEigen(const mrpt::poses::CPose3D& p) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  const auto H = p.getHomogeneousMatrixVal<mrpt::math::CMatrixDouble44>();
  T.matrix() = H.asEigen();
  return T;
}

mrpt::poses::CPose3D toMrpt(const Eigen::Isometry3d& T) {
  mrpt::math::CMatrixDouble44 H;
  H.asEigen() = T.matrix();
  return mrpt::poses::CPose3D{H};
}

Eigen::Quaterniond fromQwxyz(const double q_wxyz[4]) {
  Eigen::Quaterniond q(q_wxyz[0], q_wxyz[1], q_wxyz[2], q_wxyz[3]);
  const double n = q.norm();
  if (n > 0 && std::isfinite(n)) q.coeffs() /= n;
  return q;
}

void toQwxyz(const Eigen::Quaterniond& q, double q_wxyz[4]) {
  Eigen::Quaterniond n = q.normalized();
  // One sign convention (w >= 0) so that equal rotations serialise identically.
  if (n.w() < 0) n.coeffs() = -n.coeffs();
  q_wxyz[0] = n.w();
  q_wxyz[1] = n.x();
  q_wxyz[2] = n.y();
  q_wxyz[3] = n.z();
}

Eigen::Isometry3d fromPositionQwxyz(const double position[3], const double q_wxyz[4]) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = fromQwxyz(q_wxyz).toRotationMatrix();
  T.translation() = Eigen::Vector3d(position[0], position[1], position[2]);
  return T;
}

void toPositionQwxyz(const Eigen::Isometry3d& T, double position[3], double q_wxyz[4]) {
  for (int i = 0; i < 3; ++i) position[i] = T.translation()[i];
  toQwxyz(Eigen::Quaterniond(T.linear()), q_wxyz);
}

bool isFinite(const Eigen::Isometry3d& T) { return T.matrix().allFinite(); }

YawTranslation fitYawTranslation(const std::vector<Eigen::Vector3d>& a, const std::vector<Eigen::Vector3d>& b,
                                 const std::vector<double>& w) {
  double W = 0;
  Eigen::Vector3d ca = Eigen::Vector3d::Zero(), cb = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < a.size(); ++i) {
    W += w[i];
    ca += w[i] * a[i];
    cb += w[i] * b[i];
  }
  ca /= W;
  cb /= W;
  double sx = 0, sy = 0;  // sum of w (u . v) and w (u x v) over the centred 2D points
  for (size_t i = 0; i < a.size(); ++i) {
    const Eigen::Vector2d u = (a[i] - ca).head<2>(), v = (b[i] - cb).head<2>();
    sx += w[i] * u.dot(v);
    sy += w[i] * (u.x() * v.y() - u.y() * v.x());
  }
  YawTranslation r;
  r.yaw = std::atan2(sy, sx);
  const double c = std::cos(r.yaw), s = std::sin(r.yaw);
  r.t = cb - Eigen::Vector3d(c * ca.x() - s * ca.y(), s * ca.x() + c * ca.y(), ca.z());
  return r;
}

Eigen::Isometry3d fromXyzRpyDeg(const std::vector<double>& v) {
  if (v.size() != 6) throw std::invalid_argument("a pose needs 6 numbers: x y z [m] roll pitch yaw [deg]");
  constexpr double kDeg = M_PI / 180.0;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = Eigen::Vector3d(v[0], v[1], v[2]);
  T.linear() = rotationYpr(v[5] * kDeg, v[4] * kDeg, v[3] * kDeg);
  return T;
}

Eigen::Isometry3d parseExtrinsic(const std::string& text, const std::string& what) {
  std::istringstream ss(text);
  std::vector<double> v;
  for (double d; ss >> d;) {
    v.push_back(d);
    if (ss.peek() == ',') ss.ignore();
  }
  if (v.size() != 7)
    throw std::invalid_argument(what + " wants 7 numbers 'x y z qw qx qy qz', got '" +
                                text + "'");
  for (double d : v)
    if (!std::isfinite(d)) throw std::invalid_argument(what + " '" + text + "': non-finite number");
  const Eigen::Quaterniond q(v[3], v[4], v[5], v[6]);
  // A hand-typed quaternion is normalised when it is nearly unit (rounded digits), refused
  // when it is far from it (zero, or not a rotation at all).
  if (std::abs(q.norm() - 1.0) > 1e-2)
    throw std::invalid_argument(what + " '" + text + "': the quaternion (qw qx qy qz) has norm " +
                                std::to_string(q.norm()) + ", not 1");
  if (Eigen::Vector3d(v[0], v[1], v[2]).norm() > 100)
    throw std::invalid_argument(what + " '" + text + "': a lever arm above 100 m");
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = Eigen::Vector3d(v[0], v[1], v[2]);
  T.linear() = q.normalized().toRotationMatrix();
  return T;
}

}  // namespace gcslam
