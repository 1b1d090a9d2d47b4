#include "gcslam/eval/significance.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>

namespace gcslam::eval {
namespace {

// Regularised incomplete beta I_x(a, b) by its continued fraction (modified Lentz).
double betaContinuedFraction(double a, double b, double x) {
  const double tiny = 1e-300;
  double c = 1, d = 1 - (a + b) * x / (a + 1);
  if (std::abs(d) < tiny) d = tiny;
  d = 1 / d;
  double h = d;
  for (int m = 1; m <= 300; ++m) {
    const double m2 = 2.0 * m;
    double aa = m * (b - m) * x / ((a + m2 - 1) * (a + m2));
    d = 1 + aa * d;
    if (std::abs(d) < tiny) d = tiny;
    c = 1 + aa / c;
    if (std::abs(c) < tiny) c = tiny;
    d = 1 / d;
    h *= d * c;
    aa = -(a + m) * (a + b + m) * x / ((a + m2) * (a + m2 + 1));
    d = 1 + aa * d;
    if (std::abs(d) < tiny) d = tiny;
    c = 1 + aa / c;
    if (std::abs(c) < tiny) c = tiny;
    d = 1 / d;
    const double del = d * c;
    h *= del;
    if (std::abs(del - 1) < 1e-15) break;
  }
  return h;
}

double incompleteBeta(double a, double b, double x) {
  if (x <= 0) return 0;
  if (x >= 1) return 1;
  const double lbeta = std::lgamma(a + b) - std::lgamma(a) - std::lgamma(b);
  const double front = std::exp(lbeta + a * std::log(x) + b * std::log(1 - x));
  if (x < (a + 1) / (a + b + 2)) return front * betaContinuedFraction(a, b, x) / a;
  return 1 - front * betaContinuedFraction(b, a, 1 - x) / b;
}

double normalCdf(double z) { return 0.5 * std::erfc(-z / std::sqrt(2.0)); }

}  // namespace

double studentTCdf(double t, double dof) {
  const double x = dof / (dof + t * t);
  const double tail = 0.5 * incompleteBeta(dof / 2, 0.5, x);
  return t >= 0 ? 1 - tail : tail;
}

TestResult wilcoxonSignedRank(const std::vector<double>& a, const std::vector<double>& b) {
  if (a.size() != b.size()) throw std::invalid_argument("paired test needs equal sizes");
  std::vector<double> d;
  for (size_t i = 0; i < a.size(); ++i)
    if (a[i] != b[i]) d.push_back(a[i] - b[i]);
  TestResult r;
  r.n = static_cast<int>(d.size());
  if (r.n == 0) return r;
  std::vector<size_t> idx(d.size());
  std::iota(idx.begin(), idx.end(), 0);
  std::sort(idx.begin(), idx.end(), [&](size_t i, size_t j) { return std::abs(d[i]) < std::abs(d[j]); });
  std::vector<double> rank(d.size());
  double tie_term = 0;
  for (size_t i = 0; i < idx.size();) {
    size_t j = i;
    while (j + 1 < idx.size() && std::abs(d[idx[j + 1]]) == std::abs(d[idx[i]])) ++j;
    const double avg = 0.5 * (i + j) + 1;  // ranks are 1-based
    for (size_t k = i; k <= j; ++k) rank[idx[k]] = avg;
    const double t = static_cast<double>(j - i + 1);
    if (t > 1) tie_term += t * t * t - t;
    i = j + 1;
  }
  double w_plus = 0;
  for (size_t i = 0; i < d.size(); ++i)
    if (d[i] > 0) w_plus += rank[i];
  r.statistic = w_plus;
  const int n = r.n;
  const double total = n * (n + 1) / 2.0;
  if (n <= 50) {
    // Exact distribution of W+ under the null, ties included: twice an average rank is an
    // integer, so count the sign patterns by their doubled rank sum (subset-sum DP).
    std::vector<int> w2(d.size());
    int max_sum = 0;
    for (size_t i = 0; i < d.size(); ++i) {
      w2[i] = static_cast<int>(std::lround(2 * rank[i]));
      max_sum += w2[i];
    }
    std::vector<double> count(max_sum + 1, 0.0);
    count[0] = 1;
    for (int w : w2)
      for (int s = max_sum; s >= w; --s) count[s] += count[s - w];
    const double all = std::pow(2.0, n);
    const int observed = static_cast<int>(std::lround(2 * w_plus));
    const int low = std::min(observed, max_sum - observed);
    double tail = 0;
    for (int s = 0; s <= low; ++s) tail += count[s];
    r.p_value = std::min(1.0, 2.0 * tail / all);
    r.exact = true;
  } else {
    const double mean = total / 2;
    const double var = n * (n + 1) * (2.0 * n + 1) / 24.0 - tie_term / 48.0;
    const double z = var > 0 ? (w_plus - mean) / std::sqrt(var) : 0;
    r.p_value = std::min(1.0, 2.0 * (1 - normalCdf(std::abs(z))));
  }
  return r;
}

TestResult pairedTTest(const std::vector<double>& a, const std::vector<double>& b) {
  if (a.size() != b.size()) throw std::invalid_argument("paired test needs equal sizes");
  TestResult r;
  r.n = static_cast<int>(a.size());
  if (r.n < 2) return r;
  double mean = 0;
  for (size_t i = 0; i < a.size(); ++i) mean += a[i] - b[i];
  mean /= r.n;
  double var = 0;
  for (size_t i = 0; i < a.size(); ++i) var += std::pow(a[i] - b[i] - mean, 2);
  var /= (r.n - 1);
  if (var <= 0) {
    r.statistic = mean == 0 ? 0 : std::copysign(INFINITY, mean);
    r.p_value = mean == 0 ? 1 : 0;
    return r;
  }
  r.statistic = mean / std::sqrt(var / r.n);
  r.p_value = 2 * (1 - studentTCdf(std::abs(r.statistic), r.n - 1));
  return r;
}

}  // namespace gcslam::eval
