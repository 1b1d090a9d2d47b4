#include "gcslam/graph/gps_gate.hpp"

#include <algorithm>
#include <cmath>

#include "gcslam/common/se3.hpp"

namespace gcslam::graph {

namespace {
constexpr double kHeadingGateChi2 = 10.83;     ///< 99.9 % of chi-square, 1 DoF
constexpr double kHeadingDriftRadPerM = 1e-3;  ///< [rad/m] yaw growth since the last fix
constexpr double kHeadingGateFloorRad = 0.02;  ///< [rad] the estimate's own yaw uncertainty
constexpr double kOutlierSigmas = 3;           ///< a fix this many sigmas plus kOutlierMarginM off the first fit
constexpr double kOutlierMarginM = 1.0;        ///< [m] is left out of the second
}  // namespace

GpsGate::GpsGate(const Params& p)
    : gate_chi2_(p.gps_gate_chi2), drift_per_m_(p.gps_drift_per_m), floor_m_(p.gps_gate_floor_m),
      reacquire_after_(p.gps_reacquire_after) {}

double GpsGate::pathSinceAccepted(double path_m) const {
  return last_accepted_path_m_ ? std::abs(path_m - *last_accepted_path_m_) : 0.0;
}

GpsGate::Verdict GpsGate::position(const Eigen::Vector3d& d, const Eigen::Matrix3d& S, double since_m) {
  // The fix's covariance plus the estimate's, which grows with the path since the last fix.
  Eigen::Matrix3d cov_gate = S.transpose() * S;
  cov_gate = cov_gate.inverse();
  cov_gate.diagonal().array() += std::pow(floor_m_ + drift_per_m_ * since_m, 2);
  Verdict v;
  v.chi2 = d.dot(cov_gate.inverse() * d);
  if (v.chi2 <= gate_chi2_) {
    rejected_in_a_row_ = 0;
    v.decision = Decision::Accept;
  } else if (++rejected_in_a_row_ <= reacquire_after_) {
    v.decision = Decision::Reject;
  } else {
    rejected_in_a_row_ = 0;
    v.decision = Decision::AcceptUngated;
  }
  return v;
}

bool GpsGate::heading(double dyaw, double sigma_rad, double since_m) const {
  const double gate_sigma = std::hypot(sigma_rad, kHeadingGateFloorRad + kHeadingDriftRadPerM * since_m);
  return dyaw * dyaw <= kHeadingGateChi2 * gate_sigma * gate_sigma;
}

std::optional<EnuAlignment> alignMapToEnu(const std::vector<Eigen::Vector3d>& map,
                                          const std::vector<Eigen::Vector3d>& enu, const std::vector<double>& weights,
                                          double min_spread_m) {
  if (static_cast<int>(map.size()) < EnuAlignment::kMinFixes) return std::nullopt;
  double spread = 0;
  for (const auto& x : map) spread = std::max(spread, (x - map.front()).head<2>().norm());
  if (spread < min_spread_m) return std::nullopt;
  YawTranslation f = fitYawTranslation(map, enu, weights);
  std::vector<double> w2 = weights;
  for (size_t i = 0; i < map.size(); ++i) {
    const double c = std::cos(f.yaw), s = std::sin(f.yaw);
    const Eigen::Vector3d pred(c * map[i].x() - s * map[i].y() + f.t.x(), s * map[i].x() + c * map[i].y() + f.t.y(),
                               map[i].z() + f.t.z());
    const double sigma = std::sqrt(1.0 / weights[i]);
    if ((pred - enu[i]).norm() > kOutlierSigmas * sigma + kOutlierMarginM) w2[i] = 0;
  }
  const auto used = std::count_if(w2.begin(), w2.end(), [](double x) { return x > 0; });
  if (used < EnuAlignment::kMinFixes) return std::nullopt;
  f = fitYawTranslation(map, enu, w2);
  return EnuAlignment{f.yaw, f.t, spread};
}

}  // namespace gcslam::graph
