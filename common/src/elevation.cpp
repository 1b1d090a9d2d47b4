#include "gcslam/common/elevation.hpp"

#include <cmath>

namespace gcslam {

namespace {

// Rodrigues about the unit axis (y, -x, 0) / rho, perpendicular to p: p' = p c + (k x p) s,
// k x p = (-x z, -y z, rho^2) / rho.
template <class P>
void raise(P& x, P& y, P& z, float c, float s) {
  const float rho = std::hypot(x, y);
  if (rho < 1e-6f) return;
  const float x0 = x, y0 = y, z0 = z;
  x = x0 * c - x0 * z0 / rho * s;
  y = y0 * c - y0 * z0 / rho * s;
  z = z0 * c + rho * s;
}

}  // namespace

void raiseElevation(std::vector<LidarPoint>& points, double angle_rad) {
  if (angle_rad == 0) return;
  const float c = static_cast<float>(std::cos(angle_rad)), s = static_cast<float>(std::sin(angle_rad));
  for (auto& p : points) raise(p.x, p.y, p.z, c, s);
}

void raiseElevation(std::vector<Eigen::Vector3f>& points, double angle_rad) {
  if (angle_rad == 0) return;
  const float c = static_cast<float>(std::cos(angle_rad)), s = static_cast<float>(std::sin(angle_rad));
  for (auto& p : points) raise(p.x(), p.y(), p.z(), c, s);
}

}  // namespace gcslam
