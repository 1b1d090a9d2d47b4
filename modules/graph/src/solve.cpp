#include "gcslam/graph/solve.hpp"

#include <ceres/ceres.h>

namespace gcslam::graph {

namespace {
constexpr double kOptimumFunctionTolerance = 1e-12, kOptimumGradientTolerance = 1e-14;
}  // namespace

SolveOutcome solve(ceres::Problem& problem, int iterations, LinearSolver linear, Tolerance tolerance) {
  ceres::Solver::Options so;
  if (tolerance == Tolerance::Optimum) {
    so.function_tolerance = kOptimumFunctionTolerance;
    so.gradient_tolerance = kOptimumGradientTolerance;
  }
  so.linear_solver_type = linear == LinearSolver::Dense ? ceres::DENSE_NORMAL_CHOLESKY : ceres::SPARSE_NORMAL_CHOLESKY;
  so.max_num_iterations = iterations;
  so.num_threads = 1;
  so.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  return SolveOutcome{static_cast<int>(summary.iterations.size()), summary.final_cost};
}

}  // namespace gcslam::graph
