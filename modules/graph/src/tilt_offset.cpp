#include "gcslam/graph/tilt_offset.hpp"

#include <ceres/ceres.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <optional>
#include <sstream>
#include <utility>
#include <vector>

namespace gcslam::graph {

namespace {

constexpr double kDeg = M_PI / 180;

/// The tilt block's 2x2 covariance in a solved problem (empty if Ceres cannot compute it).
std::optional<Eigen::Matrix2d> tiltCovariance(ceres::Problem& problem, double* tilt) {
  ceres::Covariance::Options co;
  co.num_threads = 1;
  ceres::Covariance cov(co);
  const std::vector<std::pair<const double*, const double*>> blocks = {{tilt, tilt}};
  if (!cov.Compute(blocks, &problem)) return std::nullopt;
  Eigen::Matrix<double, 2, 2, Eigen::RowMajor> C;
  if (!cov.GetCovarianceBlock(tilt, tilt, C.data())) return std::nullopt;
  return Eigen::Matrix2d(C);
}

/// The data's own 1-sigma [rad] of the tilt block in its worst direction: the posterior's
/// information less the prior's; infinite when the data add next to nothing.
double dataSigma(const Eigen::Matrix2d& C, double prior_sigma) {
  const Eigen::Matrix2d info = C.inverse() - Eigen::Matrix2d::Identity() / (prior_sigma * prior_sigma);
  const double weakest = Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(info).eigenvalues().minCoeff();
  return weakest > 0 ? 1 / std::sqrt(weakest) : std::numeric_limits<double>::infinity();
}

/// `x` to 9 significant digits. Ceres orders a covariance's rows by the parameter blocks'
/// addresses (a std::map of pointers), so its last digits depend on where the allocator put
/// the blocks, which differs between two identical runs (docs/DECISIONS.md 73); a sigma has no
/// meaning there, and rounded, `gcslam run` stays bit for bit.
double significant9(double x) {
  if (!std::isfinite(x) || x == 0) return x;
  const double scale = std::pow(10.0, 8 - std::floor(std::log10(std::abs(x))));
  return std::round(x * scale) / scale;
}

/// The block's covariance at the solved point (made variable for it if it was held), the
/// data's share of it, and whether that observes the block (latched once it does).
void judgeTilt(ceres::Problem& problem, double* block, const TiltRule& rule, TiltOffset& tilt) {
  problem.SetParameterBlockVariable(block);
  const auto C = tiltCovariance(problem, block);
  if (!C) return;
  tilt.sigma = C->diagonal().cwiseSqrt().unaryExpr([](double v) { return significant9(v); });
  tilt.sigma_known = true;
  tilt.data_sigma = significant9(dataSigma(*C, rule.prior_sigma_rad));
  tilt.observed = tilt.observed || tilt.data_sigma <= rule.observed_sigma_rad;
}

}  // namespace

TiltRule TiltRule::fromParams(const Params& p) {
  return {p.gravity && p.tilt_offset, p.tilt_offset_prior_deg * kDeg, p.tilt_offset_observed_sigma_rad};
}

SolveOutcome solveWithTilt(ceres::Problem& problem, double* block, const TiltRule& rule, TiltOffset& tilt,
                           int iterations, Tolerance tolerance) {
  const bool in_problem = problem.HasParameterBlock(block);
  if (in_problem && !(rule.estimate && tilt.observed)) problem.SetParameterBlockConstant(block);
  SolveOutcome out = solve(problem, iterations, LinearSolver::Sparse, tolerance);
  if (in_problem && rule.estimate) {
    const bool was_observed = tilt.observed;
    judgeTilt(problem, block, rule, tilt);
    if (!was_observed && tilt.observed) {
      const SolveOutcome again = solve(problem, iterations, LinearSolver::Sparse, tolerance);
      out.iterations += again.iterations;
      out.cost = again.cost;
      judgeTilt(problem, block, rule, tilt);
    }
  }
  tilt.d = Eigen::Vector2d(block[0], block[1]);
  return out;
}

std::string tiltObservedNote(const TiltOffset& t) {
  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(3);
  s << "tilt offset observed (the data fix it to " << 1e3 * t.data_sigma << " mrad): estimated from now on, ("
    << 1e3 * t.d.x() << ", " << 1e3 * t.d.y() << ") mrad";
  return s.str();
}

}  // namespace gcslam::graph
