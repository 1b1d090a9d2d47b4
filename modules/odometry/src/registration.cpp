#include "gcslam/odometry/registration.hpp"

#include <ceres/ceres.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>

#include "gcslam/common/parallel.hpp"
#include "gcslam/common/timer.hpp"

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
  Eigen::Vector3d p, n;  ///< feature (body frame), map plane normal
  double d;              ///< plane offset: n . x + d = 0
};
struct LineCorr {
  Eigen::Vector3d p, c, u;  ///< feature (body frame), a map line point, its unit direction
};
struct Correspondences {
  std::vector<PlaneCorr> planes;
  std::vector<LineCorr> lines;
  size_t size() const { return planes.size() + lines.size(); }
  void append(const Correspondences& o) {
    planes.insert(planes.end(), o.planes.begin(), o.planes.end());
    lines.insert(lines.end(), o.lines.begin(), o.lines.end());
  }
};

// Information given to a degenerate direction of the Hessian, so that its covariance is large
// but finite ([1/m^2] or [1/rad^2], as the Hessian), and a regularisation of the inverse.
constexpr double kDegenerateDirectionInfo = 1e-2;
constexpr double kHessianRegularisation = 1e-9;

enum class FeatureKind { Edge, Plane };

/// Correspondences of features [begin, end) of `feats` (edges or planes) at pose (R, t): each
/// feature's nearest map points, a line (one dominant direction) or a plane (flat) by PCA.
void searchRange(const std::vector<Eigen::Vector3f>& feats, FeatureKind kind, const PointTree* tree, size_t begin,
                 size_t end, const Eigen::Matrix3d& R, const Eigen::Vector3d& t, const RegistrationParams& prm,
                 Correspondences& out) {
  if (!tree) return;
  std::vector<Eigen::Vector3f> nbr;
  for (size_t i = begin; i < end; ++i) {
    const Eigen::Vector3d pb = feats[i].cast<double>();
    const Eigen::Vector3f pw = (R * pb + t).cast<float>();
    if (tree->nearest(pw, prm.neighbours, static_cast<float>(prm.max_corr_dist_m), &nbr) < prm.neighbours) continue;
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    for (const auto& x : nbr) c += x.cast<double>();
    c /= nbr.size();
    Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
    for (const auto& x : nbr) C += (x.cast<double>() - c) * (x.cast<double>() - c).transpose();
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(C);
    if (kind == FeatureKind::Edge) {
      if (es.eigenvalues()[2] < prm.line_ratio * es.eigenvalues()[1]) continue;
      out.lines.push_back({pb, c, es.eigenvectors().col(2)});
    } else {
      const Eigen::Vector3d n = es.eigenvectors().col(0);
      bool flat = true;
      for (const auto& x : nbr) flat &= std::abs(n.dot(x.cast<double>() - c)) < prm.plane_max_offset_m;
      if (!flat || es.eigenvalues()[0] > prm.plane_ratio * es.eigenvalues()[1]) continue;
      out.planes.push_back({pb, n, -n.dot(c)});
    }
  }
}

/// Correspondences of every feature at pose (R, t), on `prm.threads` threads. The split keeps
/// the order of the joined lists fixed for a thread count (it sets the order of Ceres' sums).
Correspondences searchCorrespondences(const Features& body, const LocalMap& map, const Eigen::Matrix3d& R,
                                      const Eigen::Vector3d& t, const RegistrationParams& prm) {
  const bool two = prm.threads >= 2;
  const size_t plane_split = two ? body.planes.size() / 2 : body.planes.size();
  const size_t edge_split = two ? body.edges.size() / 2 : 0;
  Correspondences here, there;
  runSideBySide(
      prm.threads,
      [&] {
        searchRange(body.planes, FeatureKind::Plane, map.planes(), 0, plane_split, R, t, prm, here);
        searchRange(body.edges, FeatureKind::Edge, map.edges(), edge_split, body.edges.size(), R, t, prm, here);
      },
      [&] {
        searchRange(body.planes, FeatureKind::Plane, map.planes(), plane_split, body.planes.size(), R, t, prm, there);
        searchRange(body.edges, FeatureKind::Edge, map.edges(), 0, edge_split, R, t, prm, there);
      });
  here.append(there);
  return here;
}

/// A few Ceres iterations of the point-to-plane and point-to-line residuals from (q, t).
void solve(const Correspondences& c, double* q_xyzw, double* t, const RegistrationParams& prm) {
  // One loss object for all residuals, owned here (declared before the problem, so that it
  // outlives it).
  ceres::HuberLoss loss(prm.huber_m);
  ceres::Problem::Options po;
  po.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(po);
  problem.AddParameterBlock(q_xyzw, 4, new ceres::EigenQuaternionManifold());
  problem.AddParameterBlock(t, 3);
  for (const auto& pc : c.planes) problem.AddResidualBlock(new PlaneCost(pc.p, pc.n, pc.d), &loss, q_xyzw, t);
  for (const auto& lc : c.lines) problem.AddResidualBlock(new LineCost(lc.p, lc.c, lc.u), &loss, q_xyzw, t);
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;
  so.max_num_iterations = prm.solver_iterations;
  // One thread: on a few thousand residuals Ceres' thread pool costs more than it saves
  // (KITTI 0013: 13 ms of solving per scan on two threads, 6.6 ms on one).
  so.num_threads = 1;
  so.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
}

/// The Gauss-Newton Hessian of the residuals at T, in the body-frame tangent (dt, dtheta):
/// p_w = R exp(dtheta) p + t + R dt; and the sum of the squared residuals.
Eigen::Matrix<double, 6, 6> hessianAt(const Correspondences& c, const Eigen::Isometry3d& T, double* sum_sq) {
  Eigen::Matrix<double, 6, 6> H = Eigen::Matrix<double, 6, 6>::Zero();
  double sq = 0;
  const Eigen::Matrix3d R = T.linear();
  for (const auto& pc : c.planes) {
    Eigen::Matrix<double, 1, 6> J;
    J.head<3>() = pc.n.transpose() * R;
    J.tail<3>() = -pc.n.transpose() * R * skew(pc.p);
    H += J.transpose() * J;
    const double r = pc.n.dot(R * pc.p + T.translation()) + pc.d;
    sq += r * r;
  }
  for (const auto& lc : c.lines) {
    const Eigen::Matrix3d U = -skew(lc.u);  // e = (p_w - c) x u = -u x (p_w - c)
    Eigen::Matrix<double, 3, 6> J;
    J.leftCols<3>() = U * R;
    J.rightCols<3>() = -U * R * skew(lc.p);
    H += J.transpose() * J;
    sq += ((R * lc.p + T.translation() - lc.c).cross(lc.u)).squaredNorm();
  }
  *sum_sq = sq;
  return H;
}

/// Degeneracy and covariance from the Hessian (Zhang et al. 2016): along eigenvectors below
/// `degeneracy_eigen` the prediction T_init is kept; the covariance is sigma^2 H^-1 with the
/// degenerate directions given a large variance.
void degeneracyAndCovariance(const Eigen::Matrix<double, 6, 6>& H, const Eigen::Isometry3d& T_init,
                             const RegistrationParams& prm, RegistrationResult& res) {
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> es(H);
  res.eigenvalues = es.eigenvalues();
  Eigen::Matrix<double, 6, 6> P = Eigen::Matrix<double, 6, 6>::Zero();
  for (int i = 0; i < 6; ++i) {
    if (es.eigenvalues()[i] >= prm.degeneracy_eigen) P += es.eigenvectors().col(i) * es.eigenvectors().col(i).transpose();
    else res.degenerate = true;
  }
  Eigen::Isometry3d& T = res.T;
  if (res.degenerate) {
    Eigen::Matrix<double, 6, 1> d;
    d.head<3>() = T_init.linear().transpose() * (T.translation() - T_init.translation());
    d.tail<3>() = logSO3(T_init.linear().transpose() * T.linear());
    const Eigen::Matrix<double, 6, 1> dp = P * d;
    T.translation() = T_init.translation() + T_init.linear() * dp.head<3>();
    T.linear() = T_init.linear() * expSO3(dp.tail<3>());
  }
  Eigen::Matrix<double, 6, 6> Hr = H;
  for (int i = 0; i < 6; ++i)
    if (es.eigenvalues()[i] < prm.degeneracy_eigen)
      Hr += kDegenerateDirectionInfo * es.eigenvectors().col(i) * es.eigenvectors().col(i).transpose();
  Hr += kHessianRegularisation * Eigen::Matrix<double, 6, 6>::Identity();
  res.covariance = prm.residual_sigma_m * prm.residual_sigma_m * Hr.inverse();
}

}  // namespace

RegistrationResult registerScan(const Features& body, const LocalMap& map, const Eigen::Isometry3d& T_init,
                                const RegistrationParams& prm) {
  RegistrationResult res;
  res.T = T_init;
  if (map.empty()) return res;
  const Eigen::Quaterniond q(T_init.linear());
  double qa[4] = {q.x(), q.y(), q.z(), q.w()};
  double ta[3] = {T_init.translation().x(), T_init.translation().y(), T_init.translation().z()};
  Correspondences corr;
  for (int outer = 0; outer < prm.outer_iterations; ++outer) {
    {
      ScopedTimer t(&res.search_ms);
      const Eigen::Matrix3d R = Eigen::Quaterniond(qa[3], qa[0], qa[1], qa[2]).toRotationMatrix();
      corr = searchCorrespondences(body, map, R, Eigen::Vector3d(ta[0], ta[1], ta[2]), prm);
    }
    if (static_cast<int>(corr.size()) < prm.min_correspondences) break;
    ScopedTimer t(&res.solve_ms);
    solve(corr, qa, ta, prm);
  }
  res.T = Eigen::Isometry3d::Identity();
  res.T.linear() = Eigen::Quaterniond(qa[3], qa[0], qa[1], qa[2]).normalized().toRotationMatrix();
  res.T.translation() = Eigen::Vector3d(ta[0], ta[1], ta[2]);
  res.edges_used = static_cast<int>(corr.lines.size());
  res.planes_used = static_cast<int>(corr.planes.size());
  double sq = 0;
  const Eigen::Matrix<double, 6, 6> H = hessianAt(corr, res.T, &sq);
  const int n = static_cast<int>(corr.size());
  res.rms_residual_m = n ? std::sqrt(sq / n) : 0;
  degeneracyAndCovariance(H, T_init, prm, res);
  return res;
}

}  // namespace gcslam::odometry
