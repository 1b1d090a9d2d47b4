#pragma once
// SE(3) conversions between mrpt::poses::CPose3D, Eigen and the `position[3]` + `q_wxyz[4]`
// layout of our LCM messages. Rotation helpers: so3.hpp.
#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "gcslam/common/so3.hpp"

namespace mrpt::poses {
class CPose3D;
}

namespace gcslam {

Eigen::Isometry3d toEigen(const mrpt::poses::CPose3D& p);
mrpt::poses::CPose3D toMrpt(const Eigen::Isometry3d& T);

/// Pose from a translation and a w-x-y-z quaternion (normalised on the way in).
Eigen::Isometry3d fromPositionQwxyz(const double position[3], const double q_wxyz[4]);
void toPositionQwxyz(const Eigen::Isometry3d& T, double position[3], double q_wxyz[4]);

Eigen::Quaterniond fromQwxyz(const double q_wxyz[4]);
void toQwxyz(const Eigen::Quaterniond& q, double q_wxyz[4]);

/// Pose from config numbers: x y z [m], roll pitch yaw [deg] (R = Rz(yaw) Ry(pitch) Rx(roll)).
/// Throws std::invalid_argument unless there are 6.
Eigen::Isometry3d fromXyzRpyDeg(const std::vector<double>& v);

/// The weighted least-squares p_b = Rz(yaw) p_a + t over point pairs: the yaw from the
/// horizontal parts about the weighted centroids, t from the centroids (closed form). Used to
/// place a map in ENU from GPS fixes (the graph's ENU block, the viewer's fixes).
struct YawTranslation {
  double yaw = 0;                               ///< [rad]
  Eigen::Vector3d t = Eigen::Vector3d::Zero();  ///< [m]
};
YawTranslation fitYawTranslation(const std::vector<Eigen::Vector3d>& a, const std::vector<Eigen::Vector3d>& b,
                                 const std::vector<double>& w);

/// True if every coefficient is finite.
bool isFinite(const Eigen::Isometry3d& T);

/// A hand-typed extrinsic "x y z qw qx qy qz" (spaces or commas): the quaternion normalised
/// when nearly unit, refused when far from it; a lever arm above 100 m refused. Errors
/// (std::invalid_argument) start with `what` (the option or key).
Eigen::Isometry3d parseExtrinsic(const std::string& text, const std::string& what);

}  // namespace gcslam
