#include "gcslam/odometry/registration.hpp"

#include <ceres/ceres.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <chrono>
#include <thread>

#include "gcslam/odometry/preintegration.hpp"

namespace gcslam::odometry {

// From R p = p + 2 w (v x p) + 2 v x (v x p):
//   d/dv = -2 w [p]x + 2 (v p^T + (v . p) I - 2 p v^T),  d/dw = 2 v x p.
// Analytic: automatic differentiation made the solving 1.3 to 1.6 times slower.
Eigen::Vector3d rotateWithJacobian(const double* q, const Eigen::Vector3d& p, Eigen::Matrix<double, 3, 4>* J) {
  const Eigen::Vector3d v(q[0], q[1], q[2]);
  const double w = q[3];
  const Eigen::Vector3d vxp = v.cross(p);
  if (J) {
    J->leftCols<3>() = -2 * w * skew(p) +
                       2 * (v * p.transpose() + v.dot(p) * Eigen::Matrix3d::Identity() - 2 * p * v.transpose());
    J->col(3) = 2 * vxp;
  }
  return p + 2 * w * vxp + 2 * v.cross(vxp);
}

namespace {

// r = n . (R p + t) + d: signed distance of the transformed point to the map plane.
class PlaneCost : public ceres::SizedCostFunction<1, 4, 3> {
 public:
  PlaneCost(const Eigen::Vector3d& p, const Eigen::Vector3d& n, double d) : p_(p), n_(n), d_(d) {}
  bool Evaluate(double const* const* x, double* r, double** J) const override {
    Eigen::Matrix<double, 3, 4> Jq;
    const Eigen::Vector3d pw = rotateWithJacobian(x[0], p_, J && J[0] ? &Jq : nullptr) +
                               Eigen::Map<const Eigen::Vector3d>(x[1]);
    r[0] = n_.dot(pw) + d_;
    if (J && J[0]) Eigen::Map<Eigen::Matrix<double, 1, 4>>{J[0]} = n_.transpose() * Jq;
    if (J && J[1]) Eigen::Map<Eigen::Matrix<double, 1, 3>>{J[1]} = n_.transpose();
    return true;
  }

 private:
  Eigen::Vector3d p_, n_;
  double d_;
};

// r = (R p + t - c) x u = -[u]x (R p + t - c): the distance vector of the transformed point to
// the map line through c with unit direction u.
class LineCost : public ceres::SizedCostFunction<3, 4, 3> {
 public:
  LineCost(const Eigen::Vector3d& p, const Eigen::Vector3d& c, const Eigen::Vector3d& u)
      : p_(p), c_(c), U_(-skew(u)) {}
  bool Evaluate(double const* const* x, double* r, double** J) const override {
    Eigen::Matrix<double, 3, 4> Jq;
    const Eigen::Vector3d pw = rotateWithJacobian(x[0], p_, J && J[0] ? &Jq : nullptr) +
                               Eigen::Map<const Eigen::Vector3d>(x[1]);
    Eigen::Map<Eigen::Vector3d>{r} = U_ * (pw - c_);
    if (J && J[0]) Eigen::Map<Eigen::Matrix<double, 3, 4, Eigen::RowMajor>>{J[0]} = U_ * Jq;
    if (J && J[1]) Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>{J[1]} = U_;
    return true;
  }

 private:
  Eigen::Vector3d p_, c_;
  Eigen::Matrix3d U_;
};

struct PlaneCorr {
  Eigen::Vector3d p, n;
  double d;
};
struct LineCorr {
  Eigen::Vector3d p, c, u;
};

}  // namespace

RegistrationResult registerScan(const Features& body, const LocalMap& map, const Eigen::Isometry3d& T_init,
                                const RegistrationParams& prm) {
  RegistrationResult res;
  res.T = T_init;
  if (map.empty()) return res;
  Eigen::Quaterniond q(T_init.linear());
  Eigen::Vector3d t = T_init.translation();
  double qa[4] = {q.x(), q.y(), q.z(), q.w()};
  double ta[3] = {t.x(), t.y(), t.z()};
  std::vector<PlaneCorr> planes;
  std::vector<LineCorr> lines;
  for (int outer = 0; outer < prm.outer_iterations; ++outer) {
    const auto c0 = std::chrono::steady_clock::now();
    const Eigen::Quaterniond qc(qa[3], qa[0], qa[1], qa[2]);
    const Eigen::Matrix3d R = qc.toRotationMatrix();
    const Eigen::Vector3d tc(ta[0], ta[1], ta[2]);
    planes.clear();
    lines.clear();
    // Correspondences for each feature, on both cores (each thread fills its own lists).
    auto search = [&](size_t begin, size_t end, bool edges_pass, std::vector<PlaneCorr>* pl,
                      std::vector<LineCorr>* ln) {
      std::vector<Eigen::Vector3f> nbr;
      const auto& feats = edges_pass ? body.edges : body.planes;
      const PointTree* tree = edges_pass ? map.edges() : map.planes();
      if (!tree) return;
      for (size_t i = begin; i < end; ++i) {
        const Eigen::Vector3d pb = feats[i].cast<double>();
        const Eigen::Vector3f pw = (R * pb + tc).cast<float>();
        if (tree->nearest(pw, 5, static_cast<float>(prm.max_corr_dist_m), &nbr) < 5) continue;
        Eigen::Vector3d c = Eigen::Vector3d::Zero();
        for (const auto& x : nbr) c += x.cast<double>();
        c /= nbr.size();
        Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
        for (const auto& x : nbr) C += (x.cast<double>() - c) * (x.cast<double>() - c).transpose();
        const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(C);
        if (edges_pass) {
          // A line: one dominant direction.
          if (es.eigenvalues()[2] < prm.line_ratio * es.eigenvalues()[1]) continue;
          ln->push_back({pb, c, es.eigenvectors().col(2)});
        } else {
          const Eigen::Vector3d n = es.eigenvectors().col(0);
          bool flat = true;
          for (const auto& x : nbr) flat &= std::abs(n.dot(x.cast<double>() - c)) < 0.2;
          if (!flat || es.eigenvalues()[0] > prm.plane_ratio * es.eigenvalues()[1]) continue;
          pl->push_back({pb, n, -n.dot(c)});
        }
      }
    };
    std::vector<PlaneCorr> planes2;
    std::vector<LineCorr> lines2;
    if (prm.threads >= 2) {
      const size_t half = body.planes.size() / 2;
      std::thread worker([&] {
        search(half, body.planes.size(), false, &planes2, nullptr);
        search(0, body.edges.size() / 2, true, nullptr, &lines2);
      });
      search(0, half, false, &planes, nullptr);
      search(body.edges.size() / 2, body.edges.size(), true, nullptr, &lines);
      worker.join();
    } else {
      search(0, body.planes.size(), false, &planes, nullptr);
      search(0, body.edges.size(), true, nullptr, &lines);
    }
    planes.insert(planes.end(), planes2.begin(), planes2.end());
    lines.insert(lines.end(), lines2.begin(), lines2.end());
    const auto c1 = std::chrono::steady_clock::now();
    res.search_ms += std::chrono::duration<double, std::milli>(c1 - c0).count();
    if (planes.size() + lines.size() < 20) break;
    // One loss object for all residuals, owned here (declared before the problem, so that it
    // outlives it).
    ceres::HuberLoss loss(prm.huber_m);
    ceres::Problem::Options po;
    po.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    ceres::Problem problem(po);
    problem.AddParameterBlock(qa, 4, new ceres::EigenQuaternionManifold());
    problem.AddParameterBlock(ta, 3);
    for (const auto& c : planes) problem.AddResidualBlock(new PlaneCost(c.p, c.n, c.d), &loss, qa, ta);
    for (const auto& c : lines) problem.AddResidualBlock(new LineCost(c.p, c.c, c.u), &loss, qa, ta);
    ceres::Solver::Options so;
    so.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;
    so.max_num_iterations = prm.solver_iterations;
    // One thread: on a few thousand residuals Ceres' thread pool costs more than it saves
    // (KITTI 0013: 13 ms of solving per scan on two threads, 6.6 ms on one).
    so.num_threads = 1;
    so.logging_type = ceres::SILENT;
    ceres::Solver::Summary summary;
    ceres::Solve(so, &problem, &summary);
    res.solve_ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - c1).count();
  }
  const Eigen::Quaterniond qr = Eigen::Quaterniond(qa[3], qa[0], qa[1], qa[2]).normalized();
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = qr.toRotationMatrix();
  T.translation() = Eigen::Vector3d(ta[0], ta[1], ta[2]);
  res.edges_used = static_cast<int>(lines.size());
  res.planes_used = static_cast<int>(planes.size());
  // Gauss-Newton Hessian in the body-frame tangent (dt, dtheta): p_w = R exp(dtheta) p + t + R dt.
  Eigen::Matrix<double, 6, 6> H = Eigen::Matrix<double, 6, 6>::Zero();
  double sq = 0;
  const Eigen::Matrix3d R = T.linear();
  for (const auto& c : planes) {
    Eigen::Matrix<double, 1, 6> J;
    J.head<3>() = c.n.transpose() * R;
    J.tail<3>() = -c.n.transpose() * R * skew(c.p);
    H += J.transpose() * J;
    const double r = c.n.dot(R * c.p + T.translation()) + c.d;
    sq += r * r;
  }
  for (const auto& c : lines) {
    const Eigen::Matrix3d U = -skew(c.u);  // e = (p_w - c) x u = -u x (p_w - c)
    Eigen::Matrix<double, 3, 6> J;
    J.leftCols<3>() = U * R;
    J.rightCols<3>() = -U * R * skew(c.p);
    H += J.transpose() * J;
    sq += ((R * c.p + T.translation() - c.c).cross(c.u)).squaredNorm();
  }
  const int n = static_cast<int>(planes.size() + lines.size());
  res.rms_residual_m = n ? std::sqrt(sq / n) : 0;
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> es(H);
  res.eigenvalues = es.eigenvalues();
  // Keep the prediction along degenerate directions (Zhang et al. 2016).
  Eigen::Matrix<double, 6, 6> P = Eigen::Matrix<double, 6, 6>::Zero();
  for (int i = 0; i < 6; ++i) {
    if (es.eigenvalues()[i] >= prm.degeneracy_eigen) P += es.eigenvectors().col(i) * es.eigenvectors().col(i).transpose();
    else res.degenerate = true;
  }
  if (res.degenerate) {
    Eigen::Matrix<double, 6, 1> d;
    d.head<3>() = T_init.linear().transpose() * (T.translation() - T_init.translation());
    d.tail<3>() = logSO3(T_init.linear().transpose() * T.linear());
    const Eigen::Matrix<double, 6, 1> dp = P * d;
    T.translation() = T_init.translation() + T_init.linear() * dp.head<3>();
    T.linear() = T_init.linear() * expSO3(dp.tail<3>());
  }
  res.T = T;
  // Covariance: sigma^2 H^-1, with degenerate directions given a large variance.
  Eigen::Matrix<double, 6, 6> Hr = H;
  for (int i = 0; i < 6; ++i)
    if (es.eigenvalues()[i] < prm.degeneracy_eigen) Hr += 1e-2 * es.eigenvectors().col(i) * es.eigenvectors().col(i).transpose();
  Hr += 1e-9 * Eigen::Matrix<double, 6, 6>::Identity();
  res.covariance = prm.residual_sigma_m * prm.residual_sigma_m * Hr.inverse();
  return res;
}

}  // namespace gcslam::odometry
