#include "gcslam/odometry/registration.hpp"

#include <ceres/ceres.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <thread>

#include "gcslam/odometry/preintegration.hpp"

namespace gcslam::odometry {
namespace {

// r = n . (R p + t) + d: signed distance of the transformed point to the map plane.
struct PlaneCost {
  PlaneCost(const Eigen::Vector3d& p, const Eigen::Vector3d& n, double d) : p_(p), n_(n), d_(d) {}
  template <class T>
  bool operator()(const T* q, const T* t, T* r) const {
    const Eigen::Quaternion<T> R(q[3], q[0], q[1], q[2]);
    const Eigen::Matrix<T, 3, 1> pw = R * p_.cast<T>() + Eigen::Map<const Eigen::Matrix<T, 3, 1>>(t);
    r[0] = n_.cast<T>().dot(pw) + T(d_);
    return true;
  }
  static ceres::CostFunction* Create(const Eigen::Vector3d& p, const Eigen::Vector3d& n, double d) {
    return new ceres::AutoDiffCostFunction<PlaneCost, 1, 4, 3>(new PlaneCost(p, n, d));
  }
  Eigen::Vector3d p_, n_;
  double d_;
};

// r = (R p + t - c) x u: the distance vector of the transformed point to the map line through c
// with unit direction u.
struct LineCost {
  LineCost(const Eigen::Vector3d& p, const Eigen::Vector3d& c, const Eigen::Vector3d& u) : p_(p), c_(c), u_(u) {}
  template <class T>
  bool operator()(const T* q, const T* t, T* r) const {
    const Eigen::Quaternion<T> R(q[3], q[0], q[1], q[2]);
    const Eigen::Matrix<T, 3, 1> pw = R * p_.cast<T>() + Eigen::Map<const Eigen::Matrix<T, 3, 1>>(t);
    const Eigen::Matrix<T, 3, 1> e = (pw - c_.cast<T>()).cross(u_.cast<T>());
    r[0] = e[0];
    r[1] = e[1];
    r[2] = e[2];
    return true;
  }
  static ceres::CostFunction* Create(const Eigen::Vector3d& p, const Eigen::Vector3d& c, const Eigen::Vector3d& u) {
    return new ceres::AutoDiffCostFunction<LineCost, 3, 4, 3>(new LineCost(p, c, u));
  }
  Eigen::Vector3d p_, c_, u_;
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
    const size_t half = body.planes.size() / 2;
    std::thread worker([&] {
      search(half, body.planes.size(), false, &planes2, nullptr);
      search(0, body.edges.size() / 2, true, nullptr, &lines2);
    });
    search(0, half, false, &planes, nullptr);
    search(body.edges.size() / 2, body.edges.size(), true, nullptr, &lines);
    worker.join();
    planes.insert(planes.end(), planes2.begin(), planes2.end());
    lines.insert(lines.end(), lines2.begin(), lines2.end());
    if (planes.size() + lines.size() < 20) break;
    // One loss object for all residuals, owned here (declared before the problem, so that it
    // outlives it).
    ceres::HuberLoss loss(prm.huber_m);
    ceres::Problem::Options po;
    po.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    ceres::Problem problem(po);
    problem.AddParameterBlock(qa, 4, new ceres::EigenQuaternionManifold());
    problem.AddParameterBlock(ta, 3);
    for (const auto& c : planes) problem.AddResidualBlock(PlaneCost::Create(c.p, c.n, c.d), &loss, qa, ta);
    for (const auto& c : lines) problem.AddResidualBlock(LineCost::Create(c.p, c.c, c.u), &loss, qa, ta);
    ceres::Solver::Options so;
    so.linear_solver_type = ceres::DENSE_QR;
    so.max_num_iterations = prm.solver_iterations;
    so.num_threads = 2;
    so.logging_type = ceres::SILENT;
    ceres::Solver::Summary summary;
    ceres::Solve(so, &problem, &summary);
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
