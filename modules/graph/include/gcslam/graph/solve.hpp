#pragma once
// One Ceres solve of a pose-graph problem, as every tier of the graph runs it (single-threaded,
// silent), with its options named at the call site.
namespace ceres {
class Problem;
}

namespace gcslam::graph {

/// How far a solve goes. Ceres' default tolerances stop a pose graph within about a millimetre of
/// its optimum; the last solve of a run (and the batch reference) goes to the optimum itself.
enum class Tolerance { Default, Optimum };
/// Dense Cholesky for small local problems, sparse for the rest.
enum class LinearSolver { Dense, Sparse };

struct SolveOutcome {
  int iterations = 0;
  double cost = 0;  ///< final cost (half the sum of squares)
};

SolveOutcome solve(ceres::Problem& problem, int iterations, LinearSolver linear, Tolerance tolerance);

}  // namespace gcslam::graph
