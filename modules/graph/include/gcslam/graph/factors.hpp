#pragma once
// The pose graph's cost functors (Ceres, automatic differentiation). Parameter blocks:
// keyframe position p [3] and rotation q [4] (x y z w, EigenQuaternionManifold), the tilt
// offset [2] and the map-to-ENU block [4] (yaw psi, then the offset t_enu). Every residual is
// whitened (scaled by its square-root information).
#include <ceres/autodiff_cost_function.h>
#include <ceres/rotation.h>

#include <Eigen/Cholesky>
#include <Eigen/Geometry>

#include <algorithm>

namespace gcslam::graph {

/// Upper-triangular S with S^T S = cov^-1, the covariance's diagonal floored at floor^2.
template <int N>
Eigen::Matrix<double, N, N> sqrtInformation(Eigen::Matrix<double, N, N> cov, const Eigen::Matrix<double, N, 1>& floor) {
  cov = 0.5 * (cov + cov.transpose());
  for (int i = 0; i < N; ++i) cov(i, i) = std::max(cov(i, i), floor[i] * floor[i]);
  const Eigen::Matrix<double, N, N> info = cov.inverse();
  return Eigen::LLT<Eigen::Matrix<double, N, N>>(0.5 * (info + info.transpose())).matrixU();
}

/// An orthonormal basis (3x2) of the plane perpendicular to the unit vector u.
Eigen::Matrix<double, 3, 2> tangentBasis(const Eigen::Vector3d& u);

/// Relative pose between keyframes a and b (Ceres' pose_graph_3d):
///   r = S [ R_a^T (p_b - p_a) - p_ab ; 2 vec(q_ab^-1 q_a^-1 q_b) ],
/// S the upper-triangular square root of the information in the tangent order
/// (x y z [m], rx ry rz [rad]). For small errors 2 vec(dq) is the rotation vector of dq.
struct BetweenCost {
  BetweenCost(const Eigen::Isometry3d& T_ab, const Eigen::Matrix<double, 6, 6>& sqrt_info)
      : p_ab_(T_ab.translation()), q_ab_(Eigen::Quaterniond(T_ab.linear()).normalized()), sqrt_info_(sqrt_info) {}

  template <class T>
  bool operator()(const T* p_a_ptr, const T* q_a_ptr, const T* p_b_ptr, const T* q_b_ptr, T* r_ptr) const {
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> p_a(p_a_ptr), p_b(p_b_ptr);
    const Eigen::Map<const Eigen::Quaternion<T>> q_a(q_a_ptr), q_b(q_b_ptr);
    const Eigen::Quaternion<T> q_a_inv = q_a.conjugate();
    const Eigen::Quaternion<T> q_ab_est = q_a_inv * q_b;
    const Eigen::Matrix<T, 3, 1> p_ab_est = q_a_inv * (p_b - p_a);
    const Eigen::Quaternion<T> dq = q_ab_.template cast<T>().conjugate() * q_ab_est;
    Eigen::Map<Eigen::Matrix<T, 6, 1>> r(r_ptr);
    r.template head<3>() = p_ab_est - p_ab_.template cast<T>();
    r.template tail<3>() = T(2.0) * dq.vec();
    r.applyOnTheLeft(sqrt_info_.template cast<T>());
    return true;
  }
  static ceres::CostFunction* Create(const Eigen::Isometry3d& T_ab, const Eigen::Matrix<double, 6, 6>& sqrt_info) {
    return new ceres::AutoDiffCostFunction<BetweenCost, 6, 3, 4, 3, 4>(new BetweenCost(T_ab, sqrt_info));
  }

 private:
  Eigen::Vector3d p_ab_;
  Eigen::Quaterniond q_ab_;
  Eigen::Matrix<double, 6, 6> sqrt_info_;
};

/// A keyframe verified against a keyframe of a saved map whose pose T_map_prior is fixed
/// (`--map`, localise): the between factor from that pose, r = BetweenCost(T_prior_body)
/// evaluated with the first pose held at T_map_prior (6 residuals, unary on the keyframe).
struct AnchorCost {
  AnchorCost(const Eigen::Isometry3d& T_map_prior, const Eigen::Isometry3d& T_prior_body,
             const Eigen::Matrix<double, 6, 6>& sqrt_info)
      : p_m_(T_map_prior.translation()), q_m_(Eigen::Quaterniond(T_map_prior.linear()).normalized()),
        between_(T_prior_body, sqrt_info) {}

  template <class T>
  bool operator()(const T* p_ptr, const T* q_ptr, T* r_ptr) const {
    const T p_m[3] = {T(p_m_.x()), T(p_m_.y()), T(p_m_.z())};
    const T q_m[4] = {T(q_m_.x()), T(q_m_.y()), T(q_m_.z()), T(q_m_.w())};
    return between_(p_m, q_m, p_ptr, q_ptr, r_ptr);
  }
  static ceres::CostFunction* Create(const Eigen::Isometry3d& T_map_prior, const Eigen::Isometry3d& T_prior_body,
                                     const Eigen::Matrix<double, 6, 6>& sqrt_info) {
    return new ceres::AutoDiffCostFunction<AnchorCost, 6, 3, 4>(new AnchorCost(T_map_prior, T_prior_body, sqrt_info));
  }

 private:
  Eigen::Vector3d p_m_;
  Eigen::Quaterniond q_m_;
  BetweenCost between_;
};

/// The gravity factor, unary on the keyframe's rotation and on the shared tilt offset.
///
/// The IMU measures the up direction u_k in its own frame; the pose predicts it in the body
/// frame as p = R_wk^T e_z. The two frames may differ by a small, fixed tilt R_off = Exp(d)
/// with d = (dx, dy, 0) (an accelerometer bias, a LiDAR-IMU extrinsic rotation error: both
/// are constant in the body), so the prediction of the measurement is R_off^T p. With
/// B_k = [b1 b2] a fixed orthonormal basis of the plane perpendicular to u_k,
///   r = (1 / sigma) B_k^T R_off^T R_wk^T e_z,
/// two components that vanish exactly when R_off^T p is parallel to u_k (the antiparallel
/// solution is pi away) and that are, for small errors, the tilt angles of the prediction
/// about b2 and -b1: a change of yaw or position leaves them unchanged. (2 residuals.)
struct GravityCost {
  GravityCost(const Eigen::Vector3d& up_measured, double sigma_rad)
      : B_(tangentBasis(up_measured.normalized())), inv_sigma_(1.0 / sigma_rad) {}

  template <class T>
  bool operator()(const T* q_ptr, const T* tilt, T* r) const {
    const Eigen::Map<const Eigen::Quaternion<T>> q(q_ptr);
    const Eigen::Matrix<T, 3, 1> p = q.conjugate() * Eigen::Matrix<T, 3, 1>(T(0), T(0), T(1));
    const T minus_d[3] = {-tilt[0], -tilt[1], T(0)};
    T pt[3] = {p.x(), p.y(), p.z()}, corrected[3];
    ceres::AngleAxisRotatePoint(minus_d, pt, corrected);
    for (int i = 0; i < 2; ++i)
      r[i] = T(inv_sigma_) * (T(B_(0, i)) * corrected[0] + T(B_(1, i)) * corrected[1] + T(B_(2, i)) * corrected[2]);
    return true;
  }
  static ceres::CostFunction* Create(const Eigen::Vector3d& up_measured, double sigma_rad) {
    return new ceres::AutoDiffCostFunction<GravityCost, 2, 4, 2>(new GravityCost(up_measured, sigma_rad));
  }

 private:
  Eigen::Matrix<double, 3, 2> B_;
  double inv_sigma_;
};

/// A prior on the tilt offset d: r = (d - d0) / sigma (2 residuals).
struct TiltPriorCost {
  TiltPriorCost(const Eigen::Vector2d& d0, double sigma_rad) : d0_(d0), inv_sigma_(1.0 / sigma_rad) {}
  template <class T>
  bool operator()(const T* d, T* r) const {
    r[0] = T(inv_sigma_) * (d[0] - T(d0_[0]));
    r[1] = T(inv_sigma_) * (d[1] - T(d0_[1]));
    return true;
  }
  static ceres::CostFunction* Create(const Eigen::Vector2d& d0, double sigma_rad) {
    return new ceres::AutoDiffCostFunction<TiltPriorCost, 2, 2>(new TiltPriorCost(d0, sigma_rad));
  }

 private:
  Eigen::Vector2d d0_;
  double inv_sigma_;
};

/// Yaw [rad] of the body x axis, counter-clockwise from the map's x axis: atan2(R10, R00).
template <class T>
T yawOf(const Eigen::Quaternion<T>& q) {
  const Eigen::Matrix<T, 3, 1> x = q * Eigen::Matrix<T, 3, 1>(T(1), T(0), T(0));
  return ceres::atan2(x.y(), x.x());
}

/// The wrapped angle difference a - b in (-pi, pi].
template <class T>
T angleDifference(const T& a, const T& b) {
  const T d = a - b;
  return ceres::atan2(ceres::sin(d), ceres::cos(d));
}

/// The gauge of the first keyframe: its position and yaw, and (weakly when gravity levels the
/// graph, strongly otherwise) its tilt. r = [ (p - p0) / sigma_p ; dyaw / sigma_yaw ;
/// B0^T R^T e_z / sigma_tilt ] with B0 perpendicular to the first pose's own up (6 residuals).
struct PriorCost {
  PriorCost(const Eigen::Isometry3d& T0, double sigma_p, double sigma_yaw, double sigma_tilt)
      : p0_(T0.translation()), yaw0_(yawOf(Eigen::Quaterniond(T0.linear()))),
        B0_(tangentBasis(T0.linear().transpose() * Eigen::Vector3d::UnitZ())),
        inv_p_(1 / sigma_p), inv_yaw_(1 / sigma_yaw), inv_tilt_(1 / sigma_tilt) {}

  template <class T>
  bool operator()(const T* p_ptr, const T* q_ptr, T* r) const {
    const Eigen::Map<const Eigen::Quaternion<T>> q(q_ptr);
    for (int i = 0; i < 3; ++i) r[i] = T(inv_p_) * (p_ptr[i] - T(p0_[i]));
    r[3] = T(inv_yaw_) * angleDifference(yawOf(Eigen::Quaternion<T>(q)), T(yaw0_));
    const Eigen::Matrix<T, 3, 1> up = q.conjugate() * Eigen::Matrix<T, 3, 1>(T(0), T(0), T(1));
    for (int i = 0; i < 2; ++i) r[4 + i] = T(inv_tilt_) * (B0_.col(i).cast<T>().dot(up));
    return true;
  }
  static ceres::CostFunction* Create(const Eigen::Isometry3d& T0, double sigma_p, double sigma_yaw, double sigma_tilt) {
    return new ceres::AutoDiffCostFunction<PriorCost, 6, 3, 4>(new PriorCost(T0, sigma_p, sigma_yaw, sigma_tilt));
  }

 private:
  Eigen::Vector3d p0_;
  double yaw0_;
  Eigen::Matrix<double, 3, 2> B0_;
  double inv_p_, inv_yaw_, inv_tilt_;
};

/// A GPS fix on keyframe k, in the local ENU frame of the first good fix. The map frame shares
/// up with ENU but its yaw and origin are its own: the block e = (psi, t_enu) maps it,
///   r = S ( Rz(psi) (p_k + R_k l) + t_enu - p_enu ),
/// with l the antenna at the fix's time in the keyframe's body frame (lever arm and the
/// odometry's motion from the keyframe to the fix) and S the inverse square root of the fix's
/// ENU covariance (3 residuals).
struct GpsCost {
  GpsCost(const Eigen::Vector3d& p_enu, const Eigen::Vector3d& l_body, const Eigen::Matrix3d& sqrt_info)
      : p_enu_(p_enu), l_(l_body), S_(sqrt_info) {}

  template <class T>
  bool operator()(const T* p_ptr, const T* q_ptr, const T* e, T* r_ptr) const {
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> p(p_ptr);
    const Eigen::Map<const Eigen::Quaternion<T>> q(q_ptr);
    const Eigen::Matrix<T, 3, 1> a = p + q * l_.cast<T>();
    const T c = ceres::cos(e[0]), s = ceres::sin(e[0]);
    Eigen::Matrix<T, 3, 1> d(c * a.x() - s * a.y() + e[1], s * a.x() + c * a.y() + e[2], a.z() + e[3]);
    d -= p_enu_.cast<T>();
    Eigen::Map<Eigen::Matrix<T, 3, 1>> r(r_ptr);
    r = S_.cast<T>() * d;
    return true;
  }
  static ceres::CostFunction* Create(const Eigen::Vector3d& p_enu, const Eigen::Vector3d& l_body,
                                     const Eigen::Matrix3d& sqrt_info) {
    return new ceres::AutoDiffCostFunction<GpsCost, 3, 3, 4, 4>(new GpsCost(p_enu, l_body, sqrt_info));
  }

 private:
  Eigen::Vector3d p_enu_, l_;
  Eigen::Matrix3d S_;
};

/// A dual-antenna heading on keyframe k: the yaw of the body x axis at the fix's time (R_k
/// R_k_fix) in ENU is psi + its yaw in the map (the frames share up):
///   r = wrap(psi + yaw(q_k q_k_fix) - heading) / sigma (1 residual).
struct HeadingCost {
  HeadingCost(double heading_enu_rad, const Eigen::Quaterniond& q_k_fix, double sigma_rad)
      : heading_(heading_enu_rad), q_k_fix_(q_k_fix), inv_sigma_(1 / sigma_rad) {}
  template <class T>
  bool operator()(const T* q_ptr, const T* e, T* r) const {
    const Eigen::Map<const Eigen::Quaternion<T>> q(q_ptr);
    const Eigen::Quaternion<T> q_fix = q * q_k_fix_.cast<T>();
    r[0] = T(inv_sigma_) * angleDifference(e[0] + yawOf(q_fix), T(heading_));
    return true;
  }
  static ceres::CostFunction* Create(double heading_enu_rad, const Eigen::Quaterniond& q_k_fix, double sigma_rad) {
    return new ceres::AutoDiffCostFunction<HeadingCost, 1, 4, 4>(new HeadingCost(heading_enu_rad, q_k_fix, sigma_rad));
  }

 private:
  double heading_;
  Eigen::Quaterniond q_k_fix_;
  double inv_sigma_;
};

}  // namespace gcslam::graph
