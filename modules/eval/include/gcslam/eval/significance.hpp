#pragma once
// Paired significance tests for comparing two variants over the same seeds.
#include <vector>

namespace gcslam::eval {

struct TestResult {
  double statistic = 0;  ///< W+ (Wilcoxon) or t
  double p_value = 1;    ///< two-sided
  int n = 0;             ///< pairs used (Wilcoxon drops zero differences)
  bool exact = false;    ///< Wilcoxon: exact distribution (n <= 50, ties included)
};

/// Wilcoxon signed-rank test of a - b (zero differences dropped). Exact p-value for up to 50
/// pairs, ties included (average ranks); the normal approximation with tie correction above.
/// Throws std::invalid_argument on unequal sizes.
TestResult wilcoxonSignedRank(const std::vector<double>& a, const std::vector<double>& b);

/// Paired t-test of a - b, two-sided p from Student's t with n - 1 degrees of freedom.
TestResult pairedTTest(const std::vector<double>& a, const std::vector<double>& b);

/// Student's t cumulative distribution function.
double studentTCdf(double t, double dof);

}  // namespace gcslam::eval
