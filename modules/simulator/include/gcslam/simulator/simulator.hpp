#pragma once
// The simulator as an EventSource: a scenario's world, trajectory and sensors, streamed in
// timestamp order (scans stamped at their sweep start), deterministic for a seed.
#include <filesystem>
#include <memory>
#include <optional>
#include <string>

#include "gcslam/common/config.hpp"
#include "gcslam/io/event_source.hpp"
#include "gcslam/simulator/route.hpp"
#include "gcslam/simulator/sensors.hpp"

namespace gcslam::sim {

struct ScenarioParams {
  std::string scenario = "demo";
  uint32_t seed = 1;        ///< the sensors' noise and errors
  /// the world and the route (default: `seed`); two sessions of one world seed share the world
  /// frame, so their ground truths compare directly
  std::optional<uint32_t> world_seed;
  double start_s = 0;      ///< [s] the recording starts this far into the route
  double duration_s = 0;   ///< [s] from the start; 0: to the route's end
  int64_t start_utime = 1700000000000000;  ///< [us] time of the trajectory's t = 0
  WorldParams world;
  RouteParams route;
  LidarParams lidar;
  ImuParams imu;
  WheelParams wheel;
  GpsParams gps;

  /// The built-in scenarios: park, farm, urban, demo. Throws std::invalid_argument.
  static ScenarioParams preset(const std::string& name);
  /// `preset(scenario)` with the section's keys applied (strict: unknown keys are an error).
  static ScenarioParams fromYaml(const config::Section& s, const std::string& scenario);
  uint32_t worldSeed() const { return world_seed ? *world_seed : seed; }
};

/// "sim:NAME[?seed=N&world_seed=W&start=T&duration=D&day=K]": the scenario and its overrides.
struct SimSpec {
  std::string scenario;
  std::optional<uint32_t> seed, world_seed;
  std::optional<double> start_s, duration_s;
  /// Recorded this many days after day 0 (the clock, start_utime, moved by 86,400 s per day; the
  /// world and route unchanged): a later session of one map has later times.
  std::optional<int> day;
  /// The overrides given, onto `p`.
  void applyTo(ScenarioParams& p) const;
};

/// Parses a `sim:` input; nullopt if the text does not start with "sim:". Throws
/// std::invalid_argument naming the option on a malformed query.
std::optional<SimSpec> parseSimSpec(const std::string& spec);

class Simulator : public io::EventSource {
 public:
  explicit Simulator(const ScenarioParams& p);
  ~Simulator() override;
  std::optional<SensorEvent> next() override;
  double progress() const override;
  int64_t totalScans() const override { return total_scans_; }
  std::string describe() const override;
  std::optional<std::vector<StampedPose>> groundTruth() const override;
  /// The sensor errors the stack may estimate: the accelerometer's and gyro's turn-on biases,
  /// the LiDAR-IMU extrinsic rotation error (rotation vector of R_true_bl R_nominal_bl^T, body
  /// frame), and the tilt offset they make in the measured up as the graph models it,
  /// d = (b_y / g - theta_x, -b_x / g - theta_y) for a level body (modules/graph/README.md).
  std::map<std::string, double> truth() const override;
  const ImuSim& imu() const { return imu_; }

  /// Body poses at every scan's sweep start (what trajectories are compared against).
  std::vector<StampedPose> groundTruthAtScans() const { return *groundTruth(); }
  /// Body poses at the IMU rate.
  std::vector<StampedPose> groundTruthAtImuRate() const;
  const SplineTrajectory& trajectory() const { return traj_; }
  const World& world() const { return *world_; }
  const Route& route() const { return route_; }
  const LidarSim& lidar() const { return lidar_; }
  double duration() const { return t_end_ - t_begin_; }

 private:
  ScenarioParams p_;
  Route route_;
  std::unique_ptr<World> world_;
  SplineTrajectory traj_;
  LidarSim lidar_;
  ImuSim imu_;
  WheelSim wheel_;
  GpsSim gps_;
  double t_begin_, t_end_;
  int64_t k_scan_ = 0, k_imu_ = 0, k_wheel_ = 0, k_gps_ = 0, total_scans_ = 0;
};

/// Where the IMU-rate ground truth goes beside the scan-rate one: `OUT.gt.tum` ->
/// `OUT.gt_imu.tum`, `X.tum` -> `X.gt_imu.tum`, anything else gets `.gt_imu.tum` appended.
std::filesystem::path imuRateGroundTruthPath(const std::filesystem::path& gt_tum);

/// Writes the simulation's ground truth at every scan to `gt_tum` and at the IMU rate to
/// imuRateGroundTruthPath(gt_tum) (TUM files, atomically); returns the second path.
std::filesystem::path writeGroundTruth(const Simulator& sim, const std::filesystem::path& gt_tum);

}  // namespace gcslam::sim
