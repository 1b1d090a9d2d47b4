#include "gcslam/simulator/trajectory.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "gcslam/common/se3.hpp"

namespace gcslam::sim {

SplineTrajectory::SplineTrajectory(const std::vector<PoseSample>& samples, double dt) : dt_(dt) {
  if (samples.size() < 4) throw std::invalid_argument("trajectory needs at least 4 samples");
  if (dt <= 0) throw std::invalid_argument("trajectory sample spacing must be positive");
  n_ = static_cast<int>(samples.size());
  c_.resize(samples.size());
  for (size_t i = 0; i < samples.size(); ++i) {
    c_[i].head<3>() = samples[i].p;
    c_[i].tail<3>() = samples[i].ypr;
  }
  // Segment j of a uniform cubic B-spline uses control points j..j+3 and is centred between
  // the 2nd and 3rd: its start is at the time of control point j + 1.
  t0_ = samples.front().t + dt;
}

void SplineTrajectory::basis(double t, int& j, double b[4], double db[4], double ddb[4]) const {
  const double x = (std::clamp(t, startTime(), endTime()) - t0_) / dt_;
  j = std::min(static_cast<int>(std::floor(x)), n_ - 4);
  const double u = x - j, u2 = u * u, u3 = u2 * u;
  // Uniform cubic B-spline basis and its derivatives in u.
  b[0] = (1 - 3 * u + 3 * u2 - u3) / 6;
  b[1] = (4 - 6 * u2 + 3 * u3) / 6;
  b[2] = (1 + 3 * u + 3 * u2 - 3 * u3) / 6;
  b[3] = u3 / 6;
  db[0] = (-3 + 6 * u - 3 * u2) / 6;
  db[1] = (-12 * u + 9 * u2) / 6;
  db[2] = (3 + 6 * u - 9 * u2) / 6;
  db[3] = 3 * u2 / 6;
  ddb[0] = (6 - 6 * u) / 6;
  ddb[1] = (-12 + 18 * u) / 6;
  ddb[2] = (6 - 18 * u) / 6;
  ddb[3] = u;
}

Eigen::Vector3d eulerRatesToBody(const Eigen::Vector3d& ypr, const Eigen::Vector3d& ypr_dot) {
  // R = Rz(yaw) Ry(pitch) Rx(roll): omega_body = Rx^T Ry^T [0 0 yaw'] + Rx^T [0 pitch' 0] +
  // [roll' 0 0].
  const double sp = std::sin(ypr[1]), cp = std::cos(ypr[1]);
  const double sr = std::sin(ypr[2]), cr = std::cos(ypr[2]);
  const Eigen::Vector3d& d = ypr_dot;
  return {d[2] - d[0] * sp, d[1] * cr + d[0] * cp * sr, d[0] * cp * cr - d[1] * sr};
}

BodyState SplineTrajectory::at(double t) const {
  int j;
  double b[4], db[4], ddb[4];
  basis(t, j, b, db, ddb);
  Eigen::Matrix<double, 6, 1> x = Eigen::Matrix<double, 6, 1>::Zero(), dx = x, ddx = x;
  for (int i = 0; i < 4; ++i) {
    x += b[i] * c_[j + i];
    dx += db[i] * c_[j + i];
    ddx += ddb[i] * c_[j + i];
  }
  dx /= dt_;
  ddx /= dt_ * dt_;
  BodyState s;
  s.T_world_body.linear() = rotationYpr(x[3], x[4], x[5]);
  s.T_world_body.translation() = x.head<3>();
  s.v_world = dx.head<3>();
  s.a_world = ddx.head<3>();
  s.omega_body = eulerRatesToBody(x.tail<3>(), dx.tail<3>());
  return s;
}

Eigen::Isometry3d SplineTrajectory::pose(double t) const { return at(t).T_world_body; }

}  // namespace gcslam::sim
