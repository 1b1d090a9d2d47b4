#include "gcslam/odometry/prediction.hpp"

#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include <Eigen/Cholesky>

namespace gcslam::odometry {
namespace {

constexpr int kMaxIterations = 10;  ///< Gauss-Newton steps of the prediction problem
constexpr double kCovarianceRegularisation = 1e-12;  ///< added to the increments' covariance

// Pre-integration residual (Forster eq. (45)), whitened by the square-root information of the
// increments: r = L^T [ log(dR^T R_i^T R_j) ; R_i^T (v_j - v_i - g dt) - dV ;
//                       R_i^T (p_j - p_i - v_i dt - g dt^2 / 2) - dP ].
// Parameters: q_j (x y z w), p_j, v_j, v_i; the previous attitude and position are fixed.
struct ImuCost {
  ImuCost(const Eigen::Matrix3d& R_i, const Eigen::Vector3d& p_i, const Preintegration& pre, double g)
      : R_i_(R_i), p_i_(p_i), dR_(pre.dR()), dV_(pre.dV()), dP_(pre.dP()), dt_(pre.dt()), g_(0, 0, -g) {
    const Eigen::Matrix<double, 9, 9> info =
        (pre.covariance() + kCovarianceRegularisation * Eigen::Matrix<double, 9, 9>::Identity()).inverse();
    sqrt_info_ = Eigen::LLT<Eigen::Matrix<double, 9, 9>>(info).matrixU();
  }
  template <class T>
  bool operator()(const T* q, const T* p, const T* v, const T* vi, T* res) const {
    using V3 = Eigen::Matrix<T, 3, 1>;
    const Eigen::Quaternion<T> Rj(q[3], q[0], q[1], q[2]);
    const Eigen::Map<const V3> pj(p), vj(v), v_i(vi);
    const Eigen::Matrix<T, 3, 3> Ri = R_i_.cast<T>();
    // Rotation error as an angle-axis vector.
    const Eigen::Quaternion<T> e = Eigen::Quaternion<T>(dR_.cast<T>()).conjugate() *
                                   Eigen::Quaternion<T>(Ri) .conjugate() * Rj;
    T qe[4] = {e.w(), e.x(), e.y(), e.z()}, aa[3];
    ceres::QuaternionToAngleAxis(qe, aa);
    Eigen::Matrix<T, 9, 1> r;
    r.template head<3>() = V3(aa[0], aa[1], aa[2]);
    r.template segment<3>(3) = Ri.transpose() * (vj - v_i - g_.cast<T>() * T(dt_)) - dV_.cast<T>();
    r.template tail<3>() = Ri.transpose() * (pj - p_i_.cast<T>() - v_i * T(dt_) - T(0.5 * dt_ * dt_) * g_.cast<T>()) -
                           dP_.cast<T>();
    Eigen::Map<Eigen::Matrix<T, 9, 1>> whitened(res);
    whitened = sqrt_info_.cast<T>() * r;
    return true;
  }
  Eigen::Matrix3d R_i_;
  Eigen::Vector3d p_i_;
  Eigen::Matrix3d dR_;
  Eigen::Vector3d dV_, dP_;
  double dt_;
  Eigen::Vector3d g_;
  Eigen::Matrix<double, 9, 9> sqrt_info_;
};

// Wheel odometry: r = (R_j^T v_j - v_wheel) / sigma.
struct WheelCost {
  explicit WheelCost(const WheelVelocity& w) : w_(w) {}
  template <class T>
  bool operator()(const T* q, const T* v, T* res) const {
    const Eigen::Quaternion<T> Rj(q[3], q[0], q[1], q[2]);
    const Eigen::Matrix<T, 3, 1> vb = Rj.conjugate() * Eigen::Map<const Eigen::Matrix<T, 3, 1>>(v);
    for (int i = 0; i < 3; ++i) res[i] = (vb[i] - T(w_.v_body[i])) / T(w_.sigma[i]);
    return true;
  }
  WheelVelocity w_;
};

// Prior on the previous velocity: r = (v_i - v_i_estimate) / sigma.
struct VelocityPrior {
  VelocityPrior(const Eigen::Vector3d& v, double sigma) : v_(v), s_(sigma) {}
  template <class T>
  bool operator()(const T* v, T* res) const {
    for (int i = 0; i < 3; ++i) res[i] = (v[i] - T(v_[i])) / T(s_);
    return true;
  }
  Eigen::Vector3d v_;
  double s_;
};

}  // namespace

PredictionResult predictState(const Eigen::Matrix3d& R_i, const Eigen::Vector3d& p_i,
                              const Eigen::Vector3d& v_i, const Preintegration& pre, double gravity,
                              const std::optional<WheelVelocity>& wheel, double v_prior_sigma) {
  PredictionResult out;
  // The closed form is the solution of the IMU and prior residuals alone, and the start.
  pre.predict(R_i, v_i, p_i, gravity, &out.R, &out.v, &out.p);
  if (!wheel || pre.dt() <= 0) return out;
  Eigen::Quaterniond qj(out.R);
  double q[4] = {qj.x(), qj.y(), qj.z(), qj.w()};
  double p[3] = {out.p.x(), out.p.y(), out.p.z()}, v[3] = {out.v.x(), out.v.y(), out.v.z()};
  double vi[3] = {v_i.x(), v_i.y(), v_i.z()};
  ceres::Problem problem;
  problem.AddParameterBlock(q, 4, new ceres::EigenQuaternionManifold());
  problem.AddResidualBlock(new ceres::AutoDiffCostFunction<ImuCost, 9, 4, 3, 3, 3>(new ImuCost(R_i, p_i, pre, gravity)),
                           nullptr, q, p, v, vi);
  problem.AddResidualBlock(new ceres::AutoDiffCostFunction<WheelCost, 3, 4, 3>(new WheelCost(*wheel)), nullptr, q, v);
  problem.AddResidualBlock(new ceres::AutoDiffCostFunction<VelocityPrior, 3, 3>(new VelocityPrior(v_i, v_prior_sigma)),
                           nullptr, vi);
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_QR;
  so.max_num_iterations = kMaxIterations;
  so.num_threads = 1;
  so.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  out.R = Eigen::Quaterniond(q[3], q[0], q[1], q[2]).normalized().toRotationMatrix();
  out.p = Eigen::Vector3d(p[0], p[1], p[2]);
  out.v = Eigen::Vector3d(v[0], v[1], v[2]);
  out.used_wheel = true;
  out.iterations = static_cast<int>(summary.iterations.size());
  return out;
}

}  // namespace gcslam::odometry
