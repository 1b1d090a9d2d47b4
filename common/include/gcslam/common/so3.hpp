#pragma once
// Rotation helpers, once for the whole tree: the SO(3) exponential and logarithm, the skew
// matrix, the right Jacobian, yaw-pitch-roll and the angle of a rotation.
#include <Eigen/Core>
#include <Eigen/Geometry>

namespace gcslam {

/// [v]x: skew(v) * p = v x p.
Eigen::Matrix3d skew(const Eigen::Vector3d& v);
/// Exp: the rotation by |w| [rad] about w / |w| (first order below 1e-10 rad).
Eigen::Matrix3d expSO3(const Eigen::Vector3d& w);
/// Log: the rotation vector [rad] of R, angle in [0, pi].
Eigen::Vector3d logSO3(const Eigen::Matrix3d& R);
/// Right Jacobian J_r(w): Exp(w + d) ~ Exp(w) Exp(J_r(w) d) (Forster et al. 2017, eq. (8)).
Eigen::Matrix3d rightJacobianSO3(const Eigen::Vector3d& w);

/// Rotation from yaw, pitch, roll [rad], applied as R = Rz(yaw) Ry(pitch) Rx(roll).
Eigen::Matrix3d rotationYpr(double yaw, double pitch, double roll);
/// Rotation angle [rad] of R in [0, pi].
double rotationAngle(const Eigen::Matrix3d& R);

}  // namespace gcslam
