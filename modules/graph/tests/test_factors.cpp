// The graph's cost functors: automatic derivatives against numeric ones
// (ceres::GradientChecker, on the quaternion manifold), and what each residual measures.
#include <gtest/gtest.h>

#include <ceres/gradient_checker.h>
#include <ceres/manifold.h>

#include <memory>

#include "gcslam/common/so3.hpp"
#include "gcslam/graph/factors.hpp"

using namespace gcslam;
using namespace gcslam::graph;

namespace {

constexpr double kDeg = M_PI / 180;

void toXyzw(const Eigen::Quaterniond& q, double* x) {
  x[0] = q.x();
  x[1] = q.y();
  x[2] = q.z();
  x[3] = q.w();
}

/// Checks `cost` at `params` against numeric differentiation; the blocks flagged in `quaternion`
/// on the EigenQuaternionManifold.
void checkGradient(ceres::CostFunction* cost, std::vector<double*> params, std::vector<bool> quaternion) {
  std::unique_ptr<ceres::CostFunction> owner(cost);
  ceres::EigenQuaternionManifold qm;
  std::vector<const ceres::Manifold*> manifolds;
  for (bool q : quaternion) manifolds.push_back(q ? &qm : nullptr);
  ceres::NumericDiffOptions nd;
  ceres::GradientChecker checker(cost, &manifolds, nd);
  ceres::GradientChecker::ProbeResults results;
  checker.Probe(params.data(), 1e-7, &results);
  ASSERT_TRUE(results.return_value);
  // GradientChecker's own verdict is relative per entry, which entries that are zero in theory
  // (a tilt residual against a yaw change) fail on rounding alone: compare each Jacobian on the
  // manifold relative to the scale of the larger entry.
  ASSERT_EQ(results.local_jacobians.size(), params.size());
  for (size_t k = 0; k < params.size(); ++k) {
    const auto& user = results.local_jacobians[k];
    const auto& numeric = results.local_numeric_jacobians[k];
    const double scale = std::max(1.0, numeric.cwiseAbs().maxCoeff());
    EXPECT_LT((user - numeric).cwiseAbs().maxCoeff() / scale, 1e-6) << "block " << k << "\n" << results.error_log;
  }
}

}  // namespace

TEST(Factors, TangentBasisIsOrthonormalAndPerpendicular) {
  for (const Eigen::Vector3d& u : {Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(0.3, -0.2, 0.93)}) {
    const Eigen::Vector3d n = u.normalized();
    const Eigen::Matrix<double, 3, 2> B = tangentBasis(n);
    EXPECT_LT((B.transpose() * B - Eigen::Matrix2d::Identity()).norm(), 1e-12);
    EXPECT_LT((B.transpose() * n).norm(), 1e-12);
  }
}

TEST(Factors, GravityResidualIsTheTiltAndIgnoresYaw) {
  const Eigen::Matrix3d R = rotationYpr(0.7, 2 * kDeg, -3 * kDeg);
  const Eigen::Vector3d up = R.transpose() * Eigen::Vector3d::UnitZ();
  const double sigma = 1e-3;
  GravityCost cost(up, sigma);
  double q[4], tilt[2] = {0, 0}, r[2];
  // At the true attitude: zero, whatever the yaw.
  for (double yaw : {0.7, -2.0, 3.0}) {
    toXyzw(Eigen::Quaterniond(rotationYpr(yaw, 2 * kDeg, -3 * kDeg)), q);
    cost(q, tilt, r);
    EXPECT_LT(std::hypot(r[0], r[1]), 1e-9) << "yaw " << yaw;
  }
  // A tilt error of e radians gives a residual of e / sigma.
  for (double e : {1e-4, 1e-3, 1e-2}) {
    toXyzw(Eigen::Quaterniond(R * expSO3(Eigen::Vector3d(e, 0, 0))), q);
    cost(q, tilt, r);
    EXPECT_NEAR(std::hypot(r[0], r[1]), e / sigma, 1e-3 * e / sigma) << e;
  }
  // A tilt offset equal to the body-fixed rotation between the two frames cancels it.
  const Eigen::Vector3d d(2e-3, -1e-3, 0);
  GravityCost offset_cost(expSO3(d).transpose() * up, sigma);
  toXyzw(Eigen::Quaterniond(R), q);
  double dd[2] = {d.x(), d.y()};
  offset_cost(q, dd, r);
  EXPECT_LT(std::hypot(r[0], r[1]), 1e-9);
  offset_cost(q, tilt, r);
  EXPECT_NEAR(std::hypot(r[0], r[1]), d.norm() / sigma, 1e-3 * d.norm() / sigma);
}

TEST(Factors, GradientsMatchNumericDifferentiation) {
  const Eigen::Quaterniond qa = Eigen::Quaterniond(rotationYpr(0.4, 0.05, -0.1));
  const Eigen::Quaterniond qb = Eigen::Quaterniond(rotationYpr(0.9, -0.02, 0.08));
  double q_a[4], q_b[4], p_a[3] = {1, 2, 0.5}, p_b[3] = {4, 1, 0.2}, tilt[2] = {3e-3, -2e-3}, enu[4] = {0.6, 5, -3, 1};
  toXyzw(qa, q_a);
  toXyzw(qb, q_b);
  Eigen::Isometry3d T_ab = Eigen::Isometry3d::Identity();
  T_ab.linear() = rotationYpr(0.45, -0.06, 0.15);
  T_ab.translation() << 2.8, -1.9, -0.4;
  Eigen::Matrix<double, 6, 6> S = Eigen::Matrix<double, 6, 6>::Identity() * 10;
  S(0, 3) = 1.5;
  S(2, 5) = -0.7;
  checkGradient(BetweenCost::Create(T_ab, S), {p_a, q_a, p_b, q_b}, {false, true, false, true});
  checkGradient(GravityCost::Create(Eigen::Vector3d(0.05, -0.03, 1).normalized(), 2e-3), {q_a, tilt}, {true, false});
  checkGradient(TiltPriorCost::Create(Eigen::Vector2d(1e-3, -2e-3), 0.017), {tilt}, {false});
  Eigen::Isometry3d T0 = Eigen::Isometry3d::Identity();
  T0.linear() = rotationYpr(0.3, 0.01, 0.02);
  checkGradient(PriorCost::Create(T0, 1e-3, 1e-3, 0.1), {p_a, q_a}, {false, true});
  Eigen::Matrix3d Sg = Eigen::Matrix3d::Identity() * 20;
  Sg(0, 2) = 3;
  checkGradient(GpsCost::Create(Eigen::Vector3d(7, 2, 1.5), Eigen::Vector3d(0.2, -0.1, 0.5), Sg), {p_a, q_a, enu},
                {false, true, false});
  checkGradient(HeadingCost::Create(1.1, Eigen::Quaterniond(rotationYpr(0.05, 0, 0)), 0.01), {q_a, enu}, {true, false});
}

TEST(Factors, BetweenResidualIsZeroAtTheMeasurement) {
  Eigen::Isometry3d Ta = Eigen::Isometry3d::Identity(), Tab = Eigen::Isometry3d::Identity();
  Ta.linear() = rotationYpr(1.0, 0.1, -0.2);
  Ta.translation() << 3, 4, 5;
  Tab.linear() = rotationYpr(-0.3, 0.05, 0.02);
  Tab.translation() << 1, -2, 0.3;
  const Eigen::Isometry3d Tb = Ta * Tab;
  BetweenCost cost(Tab, Eigen::Matrix<double, 6, 6>::Identity());
  double pa[3], qa[4], pb[3], qb[4], r[6];
  for (int i = 0; i < 3; ++i) {
    pa[i] = Ta.translation()[i];
    pb[i] = Tb.translation()[i];
  }
  toXyzw(Eigen::Quaterniond(Ta.linear()), qa);
  toXyzw(Eigen::Quaterniond(Tb.linear()), qb);
  cost(pa, qa, pb, qb, r);
  const double norm = Eigen::Map<Eigen::Matrix<double, 6, 1>>(r).norm();
  EXPECT_LT(norm, 1e-12);
  // A rotation error of e about the body's z axis shows as e in the last residual.
  toXyzw(Eigen::Quaterniond(Tb.linear() * expSO3(Eigen::Vector3d(0, 0, 1e-3))), qb);
  cost(pa, qa, pb, qb, r);
  EXPECT_NEAR(r[5], 1e-3, 1e-9);
}
