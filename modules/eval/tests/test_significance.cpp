#include <gtest/gtest.h>

#include "gcslam/eval/significance.hpp"

using namespace gcslam::eval;

TEST(Significance, WilcoxonExact) {
  // All 8 differences positive: W+ = 36, exact two-sided p = 2 / 2^8.
  const std::vector<double> a = {2, 3, 4, 5, 6, 7, 8, 9}, b = {1, 1, 1, 1, 1, 1, 1, 1};
  const auto r = wilcoxonSignedRank(a, b);
  EXPECT_TRUE(r.exact);
  EXPECT_DOUBLE_EQ(r.statistic, 36);
  EXPECT_NEAR(r.p_value, 2.0 / 256, 1e-12);
  // Differences 1..5 with signs + + - + +: W+ = 12, W- = 3. Five subsets of {1..5} sum to 3
  // or less ({}, {1}, {2}, {3}, {1,2}): p = 2 * 5/32 = 0.3125 (scipy.stats.wilcoxon agrees).
  const auto s = wilcoxonSignedRank({1, 2, -3, 4, 5}, {0, 0, 0, 0, 0});
  EXPECT_DOUBLE_EQ(s.statistic, 12);
  EXPECT_NEAR(s.p_value, 2 * 5.0 / 32, 1e-12);
  // Six tied differences of one sign: exact p = 2 / 2^6 (scipy: 0.03125).
  const auto t = wilcoxonSignedRank({0, 0, 0, 0, 0, 0}, {0.5, 0.5, 0.5, 0.5, 0.5, 0.5});
  EXPECT_TRUE(t.exact);
  EXPECT_NEAR(t.p_value, 0.03125, 1e-12);
  // Ties of both signs: d = 1, -1, 2, 2, 3 -> ranks 1.5, 1.5, 3.5, 3.5, 5, W+ = 13.5.
  // Sign patterns with doubled sum <= 3 (W+ <= 1.5): {}, {1.5}, {1.5'} -> p = 2 * 3/32.
  const auto u = wilcoxonSignedRank({1, -1, 2, 2, 3}, {0, 0, 0, 0, 0});
  EXPECT_DOUBLE_EQ(u.statistic, 13.5);
  EXPECT_NEAR(u.p_value, 2 * 3.0 / 32, 1e-12);
  // Zero differences are dropped; identical samples give p = 1.
  EXPECT_DOUBLE_EQ(wilcoxonSignedRank({1, 2}, {1, 2}).p_value, 1);
  EXPECT_THROW(wilcoxonSignedRank({1}, {1, 2}), std::invalid_argument);
}

TEST(Significance, PairedT) {
  // d = 1..5: mean 3, sd sqrt(2.5), t = 3 / (sqrt(2.5) / sqrt(5)) = 4.2426, dof 4,
  // two-sided p = 0.013236 (scipy.stats.ttest_1samp).
  const auto r = pairedTTest({1, 2, 3, 4, 5}, {0, 0, 0, 0, 0});
  EXPECT_NEAR(r.statistic, 4.242640687, 1e-6);
  EXPECT_NEAR(r.p_value, 0.013236, 2e-6);
  EXPECT_NEAR(studentTCdf(2.776445, 4), 0.975, 1e-6);
  EXPECT_NEAR(studentTCdf(0, 7), 0.5, 1e-12);
  EXPECT_NEAR(studentTCdf(-1.812461, 10), 0.05, 1e-6);
}
