#pragma once
// The GPS policy of the graph: which fixes and dual-antenna headings enter it (chi-square gates
// against the estimate, whose uncertainty grows with the odometry's path since the last accepted
// fix), and the map-to-ENU alignment that lets the first fixes in (ALGORITHMS.md "GPS factor").
#include <Eigen/Core>
#include <optional>
#include <vector>

#include "gcslam/graph/params.hpp"

namespace gcslam::graph {

class GpsGate {
 public:
  explicit GpsGate(const Params& p);

  enum class Decision {
    Accept,
    /// Past the gate, but after `gps_reacquire_after` rejections in a row the estimate is the
    /// suspect (a long outage): the fix is taken (its Huber loss still bounds it).
    AcceptUngated,
    Reject,
  };
  struct Verdict {
    Decision decision = Decision::Accept;
    double chi2 = 0;  ///< of the fix against the estimate, with the drift allowed
  };
  /// The odometry's path [m] from the keyframe of the last accepted fix to one at `path_m` (0
  /// before the first).
  double pathSinceAccepted(double path_m) const;
  /// A fix `d` [m] from the estimate (predicted minus measured ENU position), `S` the upper
  /// square root of its information, `since_m` pathSinceAccepted(). Counts the rejections in a row.
  Verdict position(const Eigen::Vector3d& d, const Eigen::Matrix3d& S, double since_m);
  /// Whether a heading `dyaw` [rad] from the estimate, of 1-sigma `sigma_rad` [rad], is kept.
  bool heading(double dyaw, double sigma_rad, double since_m) const;
  /// A fix of the keyframe at `path_m` [m] entered the graph.
  void accepted(double path_m) { last_accepted_path_m_ = path_m; }

 private:
  double gate_chi2_, drift_per_m_, floor_m_;
  int reacquire_after_;
  int rejected_in_a_row_ = 0;
  std::optional<double> last_accepted_path_m_;
};

/// The map's yaw is arbitrary: p_enu = Rz(yaw) p_map + t, fitted (weighted, common
/// fitYawTranslation) from the antenna's map positions and their fixes once the route has spread
/// `min_spread_m` horizontally from the first (before, the yaw is unobservable), then once more
/// without the fixes far from that fit (multipath, a jump). nullopt until then, or with fewer
/// than kMinFixes usable fixes.
struct EnuAlignment {
  double yaw = 0;                               ///< [rad]
  Eigen::Vector3d t = Eigen::Vector3d::Zero();  ///< [m]
  double spread_m = 0;                          ///< [m] of the fixes used
  static constexpr int kMinFixes = 5;
};
std::optional<EnuAlignment> alignMapToEnu(const std::vector<Eigen::Vector3d>& map, const std::vector<Eigen::Vector3d>& enu,
                                          const std::vector<double>& weights, double min_spread_m);

}  // namespace gcslam::graph
