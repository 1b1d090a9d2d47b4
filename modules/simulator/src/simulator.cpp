#include "gcslam/simulator/simulator.hpp"

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <sstream>
#include <stdexcept>

#include "gcslam/common/so3.hpp"
#include "gcslam/common/time.hpp"
#include "gcslam/common/trajectory.hpp"

namespace gcslam::sim {

namespace {

void demoPreset(ScenarioParams& p) {
  // About 60 s in a small park: the default data of scripts/demo and of the tests.
  p.world.size_x = 180;
  p.world.size_y = 120;
  p.world.hill_amplitude = 1.5;
  p.world.hill_wavelength = 150;
  p.world.trees_per_ha = 40;
  p.world.bushes_per_ha = 25;
  p.world.buildings_per_ha = 2;
  p.world.poles_per_km = 25;
  p.world.cars_per_km = 15;
  p.route.shape = "demo";
  p.route.extent_x = 40;
  p.route.extent_y = 26;
  p.route.length_m = 0;  // the longest loop of 40 m x 26 m: 104 m
  p.route.speed_min = 1.5;
  p.route.speed_max = 2.5;
  p.wheel.enabled = true;
  p.gps.dual_antenna = true;
}

void parkPreset(ScenarioParams& p) {
  // A closed loop of at least 3 km inside 1000 m x 500 m, no revisit; six-wheeled cart at
  // 1-3 m/s; VLP-16, 6-axis IMU, dual-antenna RTK, wheel odometry.
  p.route.shape = "loop";
  p.route.length_m = 3100;
  p.wheel.enabled = true;
  p.gps.dual_antenna = true;
}

void farmPreset(ScenarioParams& p) {
  // About 720 m on foot through crops off the roads; handheld RS-16 with walking motion;
  // single-antenna RTK.
  p.world.size_x = 300;
  p.world.size_y = 220;
  p.world.hill_amplitude = 2;
  p.world.hill_wavelength = 300;
  p.world.trees_per_ha = 5;
  p.world.bushes_per_ha = 5;
  p.world.buildings_per_ha = 0.1;
  p.world.poles_per_km = 0;
  p.world.fences = false;
  p.world.crop_rows = true;
  p.world.clearance_m = 1.0;
  p.route.shape = "meander";
  p.route.extent_x = 260;
  p.route.extent_y = 180;
  p.route.length_m = 720;
  p.route.speed_min = 1.1;
  p.route.speed_max = 1.5;
  p.route.lateral_accel_max = 0.8;
  p.route.walking = true;
  p.route.body_height = 1.3;
  // RoboSense RS-LiDAR-16 datasheet: 150 m range, +-2 cm accuracy.
  p.lidar.model = "rs16";
  p.lidar.max_range_m = 150;
  p.lidar.range_sigma_m = 0.02;
  p.lidar.T_body_lidar = {0.05, 0, 0.15, 0, 0, 0};
  p.gps.rate_hz = 10;
}

void urbanPreset(ScenarioParams& p) {
  // KITTI-like: about 700 m with a loop and a revisit, HDL-64E on a car at 5-12 m/s.
  p.world.size_x = 440;
  p.world.size_y = 320;
  p.world.hill_amplitude = 1.5;
  p.world.hill_wavelength = 400;
  p.world.trees_per_ha = 3;
  p.world.bushes_per_ha = 2;
  p.world.buildings_per_ha = 0;
  p.world.streets = true;
  p.world.poles_per_km = 25;
  p.world.cars_per_km = 30;
  p.world.fences = false;
  p.world.clearance_m = 3.0;
  p.route.shape = "streets";
  p.route.length_m = 700;
  p.route.speed_min = 5;
  p.route.speed_max = 12;
  p.route.accel_max = 1.5;
  p.route.lateral_accel_max = 2.5;
  // KITTI: OXTS 0.93 m above the ground, Velodyne at 1.73 m.
  p.route.body_height = 0.93;
  // HDL-64E S2 datasheet: 120 m range, +-2 cm accuracy.
  p.lidar.model = "hdl64";
  p.lidar.max_range_m = 120;
  p.lidar.range_sigma_m = 0.02;
  p.lidar.min_range_m = 2.5;
  p.lidar.T_body_lidar = {0.81, -0.32, 0.80, 0, 0, 0};
  p.imu.rate_hz = 100;
  p.gps.rate_hz = 10;
}

}  // namespace

ScenarioParams ScenarioParams::preset(const std::string& name) {
  ScenarioParams p;
  p.scenario = name;
  if (name == "demo") demoPreset(p);
  else if (name == "park") parkPreset(p);
  else if (name == "farm") farmPreset(p);
  else if (name == "urban") urbanPreset(p);
  else throw std::invalid_argument("unknown scenario '" + name + "' (park, farm, urban, demo)");
  return p;
}

ScenarioParams ScenarioParams::fromYaml(const config::Section& s, const std::string& scenario) {
  std::string name = scenario;
  s.get("scenario", name);
  if (!scenario.empty()) name = scenario;  // the input spec names the scenario
  ScenarioParams p = preset(name);
  int64_t seed = p.seed;
  int64_t world_seed = -1;
  s.get("seed", seed).get("world_seed", world_seed).get("start_s", p.start_s).get("duration_s", p.duration_s)
      .get("start_utime", p.start_utime);
  p.seed = static_cast<uint32_t>(seed);
  if (world_seed >= 0) p.world_seed = static_cast<uint32_t>(world_seed);
  const auto w = s.sub("world");
  w.get("size_x_m", p.world.size_x).get("size_y_m", p.world.size_y).get("grid_m", p.world.grid_m)
      .get("hill_amplitude_m", p.world.hill_amplitude).get("hill_wavelength_m", p.world.hill_wavelength)
      .get("bump_amplitude_m", p.world.bump_amplitude).get("bump_wavelength_m", p.world.bump_wavelength)
      .get("trees_per_ha", p.world.trees_per_ha).get("bushes_per_ha", p.world.bushes_per_ha)
      .get("buildings_per_ha", p.world.buildings_per_ha).get("poles_per_km", p.world.poles_per_km)
      .get("cars_per_km", p.world.cars_per_km).get("fences", p.world.fences)
      .get("crop_rows", p.world.crop_rows).get("streets", p.world.streets)
      .get("clearance_m", p.world.clearance_m);
  w.checkNoUnknownKeys();
  const auto r = s.sub("route");
  r.get("shape", p.route.shape).get("length_m", p.route.length_m).get("extent_x_m", p.route.extent_x)
      .get("extent_y_m", p.route.extent_y).get("speed_min_mps", p.route.speed_min)
      .get("speed_max_mps", p.route.speed_max).get("accel_max_mps2", p.route.accel_max)
      .get("lateral_accel_max_mps2", p.route.lateral_accel_max)
      .get("static_start_s", p.route.static_start_s).get("static_end_s", p.route.static_end_s)
      .get("body_height_m", p.route.body_height).get("walking", p.route.walking)
      .get("step_frequency_hz", p.route.step_frequency_hz).get("bob_m", p.route.bob_m)
      .get("sway_m", p.route.sway_m).get("bob_pitch_deg", p.route.bob_pitch_deg)
      .get("sway_roll_deg", p.route.sway_roll_deg);
  r.checkNoUnknownKeys();
  const auto l = s.sub("lidar");
  l.get("model", p.lidar.model).get("rate_hz", p.lidar.rate_hz).get("range_sigma_m", p.lidar.range_sigma_m)
      .get("min_range_m", p.lidar.min_range_m).get("max_range_m", p.lidar.max_range_m)
      .get("dropout_prob", p.lidar.dropout_prob).get("elevation_error_deg", p.lidar.elevation_error_deg)
      .get("elevation_offset_deg", p.lidar.elevation_offset_deg)
      .get("extrinsic_rot_error_deg", p.lidar.extrinsic_rot_error_deg)
      .get("extrinsic_trans_error_m", p.lidar.extrinsic_trans_error_m)
      .get("T_body_lidar", p.lidar.T_body_lidar);
  l.checkNoUnknownKeys();
  const auto i = s.sub("imu");
  i.get("rate_hz", p.imu.rate_hz).get("gyro_noise", p.imu.gyro_noise).get("accel_noise", p.imu.accel_noise)
      .get("gyro_bias_rw", p.imu.gyro_bias_rw).get("accel_bias_rw", p.imu.accel_bias_rw)
      .get("gyro_turn_on_bias", p.imu.gyro_turn_on_bias).get("accel_turn_on_bias", p.imu.accel_turn_on_bias)
      .get("gyro_scale_error", p.imu.gyro_scale_error).get("accel_scale_error", p.imu.accel_scale_error)
      .get("gravity_mps2", p.imu.gravity).get("time_offset_s", p.imu.time_offset_s);
  i.checkNoUnknownKeys();
  const auto wh = s.sub("wheel");
  wh.get("enabled", p.wheel.enabled).get("rate_hz", p.wheel.rate_hz).get("scale_error", p.wheel.scale_error)
      .get("slip_per_grade", p.wheel.slip_per_grade).get("speed_noise_mps", p.wheel.speed_noise)
      .get("yaw_rate_noise", p.wheel.yaw_rate_noise);
  wh.checkNoUnknownKeys();
  const auto g = s.sub("gps");
  g.get("enabled", p.gps.enabled).get("rate_hz", p.gps.rate_hz).get("fixed_sigma_m", p.gps.fixed_sigma_m)
      .get("float_sigma_m", p.gps.float_sigma_m).get("single_sigma_m", p.gps.single_sigma_m)
      .get("vertical_factor", p.gps.vertical_factor).get("outages_under_trees", p.gps.outages_under_trees)
      .get("multipath_prob", p.gps.multipath_prob).get("multipath_sigma_m", p.gps.multipath_sigma_m)
      .get("dual_antenna", p.gps.dual_antenna).get("heading_sigma_deg", p.gps.heading_sigma_deg)
      .get("lever_arm", p.gps.lever_arm).get("origin_lat_deg", p.gps.origin_lat_deg)
      .get("origin_lon_deg", p.gps.origin_lon_deg).get("origin_alt_m", p.gps.origin_alt_m);
  g.checkNoUnknownKeys();
  s.checkNoUnknownKeys();
  auto positive = [&](double v, const char* key) {
    if (!(v > 0)) throw config::ConfigError(s.path() + "." + key + " must be positive");
  };
  positive(p.lidar.rate_hz, "lidar.rate_hz");
  positive(p.imu.rate_hz, "imu.rate_hz");
  positive(p.gps.rate_hz, "gps.rate_hz");
  positive(p.wheel.rate_hz, "wheel.rate_hz");
  positive(p.world.grid_m, "world.grid_m");
  if (p.duration_s < 0) throw config::ConfigError(s.path() + ".duration_s must be >= 0");
  if (p.gps.lever_arm.size() != 3) throw config::ConfigError(s.path() + ".gps.lever_arm needs 3 numbers");
  return p;
}

std::optional<SimSpec> parseSimSpec(const std::string& spec) {
  if (spec.rfind("sim:", 0) != 0) return std::nullopt;
  SimSpec out;
  const std::string rest = spec.substr(4);
  const auto q = rest.find('?');
  out.scenario = rest.substr(0, q);
  if (q == std::string::npos) return out;
  auto seedOf = [&](const std::string& k, const std::string& v) {
    const int64_t n = config::parseInt(v, "input " + spec + ": " + k);
    if (n < 0 || n > UINT32_MAX) throw std::invalid_argument("input " + spec + ": " + k + " must be in 0.." + std::to_string(UINT32_MAX));
    return static_cast<uint32_t>(n);
  };
  std::stringstream ss(rest.substr(q + 1));
  for (std::string kv; std::getline(ss, kv, '&');) {
    const auto eq = kv.find('=');
    if (eq == std::string::npos) throw std::invalid_argument("input " + spec + ": '" + kv + "' is not key=value");
    const std::string k = kv.substr(0, eq), v = kv.substr(eq + 1);
    if (k == "seed") {
      out.seed = seedOf(k, v);
    } else if (k == "world_seed") {
      out.world_seed = seedOf(k, v);
    } else if (k == "duration") {
      out.duration_s = config::parseDouble(v, "input " + spec + ": duration");
      if (!(*out.duration_s > 0) || !std::isfinite(*out.duration_s))
        throw std::invalid_argument("input " + spec + ": duration must be a positive number of seconds");
    } else if (k == "start") {
      out.start_s = config::parseDouble(v, "input " + spec + ": start");
      if (!(*out.start_s >= 0) || !std::isfinite(*out.start_s))
        throw std::invalid_argument("input " + spec + ": start must be a number of seconds >= 0");
    } else if (k == "day") {
      const int64_t n = config::parseInt(v, "input " + spec + ": day");
      if (n < 0 || n > 36500) throw std::invalid_argument("input " + spec + ": day must be in 0..36500");
      out.day = static_cast<int>(n);
    } else {
      throw std::invalid_argument("input " + spec + ": unknown option '" + k + "' (seed, world_seed, start, duration, day)");
    }
  }
  return out;
}

void SimSpec::applyTo(ScenarioParams& p) const {
  if (seed) p.seed = *seed;
  if (world_seed) p.world_seed = *world_seed;
  if (start_s) p.start_s = *start_s;
  if (duration_s) p.duration_s = *duration_s;
  if (day) p.start_utime += int64_t{*day} * 86400 * 1000000;
}

Simulator::Simulator(const ScenarioParams& p)
    : p_(p),
      route_(makeRoute(p.route)),
      world_(std::make_unique<World>(p.world, route_.points, p.worldSeed())),
      traj_(makeTrajectory(route_, p.route, world_->terrain(), p.worldSeed())),
      lidar_(p.lidar, p.seed),
      imu_(p.imu, p.seed),
      wheel_(p.wheel, p.seed),
      gps_(p.gps, p.seed) {
  t_end_ = traj_.endTime();
  if (!std::isfinite(p.start_s) || p.start_s < 0)
    throw std::invalid_argument("simulation start " + std::to_string(p.start_s) + " s: must be a number of seconds >= 0");
  // At least a second of route after the start: the odometry needs two scans.
  if (p.start_s > t_end_ - traj_.startTime() - 1.0) {
    char b[160];
    std::snprintf(b, sizeof b, "simulation start %g s is at or beyond the end of the %s route (%.1f s)", p.start_s,
                  p.route.shape.c_str(), t_end_ - traj_.startTime());
    throw std::invalid_argument(b);
  }
  t_begin_ = traj_.startTime() + p.start_s;
  if (!std::isfinite(p.duration_s) || p.duration_s < 0)
    throw std::invalid_argument("simulation duration " + std::to_string(p.duration_s) +
                                " s: must be a positive number of seconds (0: the whole route)");
  if (p.duration_s > t_end_ - t_begin_ + 1e-6) {
    char b[160];
    std::snprintf(b, sizeof b, "simulation duration %g s is longer than the %s route after its start (%.1f s); leave it out for the whole route",
                  p.duration_s, p.route.shape.c_str(), t_end_ - t_begin_);
    throw std::invalid_argument(b);
  }
  if (p.duration_s > 0) t_end_ = std::min(t_end_, t_begin_ + p.duration_s);
  // Scans that end within the trajectory.
  total_scans_ = static_cast<int64_t>(std::floor((t_end_ - t_begin_ - 1.0 / p.lidar.rate_hz) * p.lidar.rate_hz)) + 1;
  total_scans_ = std::max<int64_t>(total_scans_, 0);
}

Simulator::~Simulator() = default;

std::optional<SensorEvent> Simulator::next() {
  const double inf = 1e300;
  const double t_scan = k_scan_ < total_scans_ ? t_begin_ + k_scan_ / p_.lidar.rate_hz : inf;
  auto stream = [&](int64_t k, double rate, bool on) {
    const double t = t_begin_ + k / rate;
    return on && t <= t_end_ ? t : inf;
  };
  const double t_imu = stream(k_imu_, p_.imu.rate_hz, /*on=*/true);  // every scenario has its IMU
  const double t_gps = stream(k_gps_, p_.gps.rate_hz, p_.gps.enabled);
  const double t_wheel = stream(k_wheel_, p_.wheel.rate_hz, p_.wheel.enabled);
  const double t = std::min({t_scan, t_imu, t_gps, t_wheel});
  if (t >= inf) return std::nullopt;
  // At equal times: IMU, GPS, wheel, then the scan (as the KITTI source orders them).
  if (t == t_imu) {
    ++k_imu_;
    return imu_.sample(traj_, t, p_.start_utime);
  }
  if (t == t_gps) {
    ++k_gps_;
    return gps_.sample(*world_, traj_, t, p_.start_utime);
  }
  if (t == t_wheel) {
    ++k_wheel_;
    return wheel_.sample(traj_, t, p_.start_utime);
  }
  ++k_scan_;
  return lidar_.scan(*world_, traj_, t, p_.start_utime + secondsToUtime(t));
}

double Simulator::progress() const {
  return total_scans_ > 0 ? static_cast<double>(k_scan_) / total_scans_ : 1.0;
}

std::string Simulator::describe() const {
  std::ostringstream ss;
  ss << "simulator " << p_.scenario << " (seed " << p_.seed;
  if (p_.worldSeed() != p_.seed) ss << ", world seed " << p_.worldSeed();
  if (p_.start_s > 0) ss << ", from " << p_.start_s << " s";
  ss << ", " << static_cast<int>(route_.length())
     << " m route, " << static_cast<int>(t_end_ - t_begin_) << " s)";
  return ss.str();
}

std::optional<std::vector<StampedPose>> Simulator::groundTruth() const {
  std::vector<StampedPose> v;
  for (int64_t k = 0; k < total_scans_; ++k) {
    const double t = t_begin_ + k / p_.lidar.rate_hz;
    v.push_back({p_.start_utime + secondsToUtime(t), traj_.pose(t)});
  }
  return v;
}

std::vector<StampedPose> Simulator::groundTruthAtImuRate() const {
  std::vector<StampedPose> v;
  for (int64_t k = 0;; ++k) {
    const double t = t_begin_ + k / p_.imu.rate_hz;
    if (t > t_end_) break;
    v.push_back({p_.start_utime + secondsToUtime(t), traj_.pose(t)});
  }
  return v;
}

std::map<std::string, double> Simulator::truth() const {
  const Eigen::Vector3d b = imu_.accelTurnOnBias(), bg = imu_.gyroTurnOnBias();
  const Eigen::Matrix3d dR = lidar_.trueExtrinsic().linear() * lidar_.nominalExtrinsic().linear().transpose();
  const Eigen::Vector3d theta = logSO3(dR);
  const double g = p_.imu.gravity;
  // The elevation errors: their mean over the rings (what a common offset estimate sees) and
  // their scatter about it.
  const std::vector<double> de = lidar_.elevationErrorsDeg();
  double mean = 0, ss = 0;
  for (double x : de) mean += x / de.size();
  for (double x : de) ss += (x - mean) * (x - mean) / de.size();
  return {{"elevation_offset_deg", mean},
          {"elevation_ring_rms_deg", std::sqrt(ss)},
          {"accel_bias_x_mps2", b.x()},
          {"accel_bias_y_mps2", b.y()},
          {"accel_bias_z_mps2", b.z()},
          {"gyro_bias_x_radps", bg.x()},
          {"gyro_bias_y_radps", bg.y()},
          {"gyro_bias_z_radps", bg.z()},
          {"extrinsic_rot_error_x_rad", theta.x()},
          {"extrinsic_rot_error_y_rad", theta.y()},
          {"extrinsic_rot_error_z_rad", theta.z()},
          {"tilt_offset_x_rad", b.y() / g - theta.x()},
          {"tilt_offset_y_rad", -b.x() / g - theta.y()}};
}

std::filesystem::path imuRateGroundTruthPath(const std::filesystem::path& gt_tum) {
  std::string s = gt_tum.string();
  const std::string suffix = ".gt.tum";
  if (s.size() > suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0)
    s.resize(s.size() - suffix.size());
  else if (gt_tum.extension() == ".tum")
    s.resize(s.size() - 4);
  return s + ".gt_imu.tum";
}

std::filesystem::path writeGroundTruth(const Simulator& sim, const std::filesystem::path& gt_tum) {
  writeTum(gt_tum, sim.groundTruthAtScans());
  const auto imu_path = imuRateGroundTruthPath(gt_tum);
  writeTum(imu_path, sim.groundTruthAtImuRate());
  return imu_path;
}

}  // namespace gcslam::sim
