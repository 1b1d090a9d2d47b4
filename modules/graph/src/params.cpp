#include "gcslam/graph/params.hpp"

namespace gcslam::graph {

Params Params::fromYaml(const config::Section& s) {
  Params p;
  s.get("mode", p.mode).get("gravity", p.gravity).get("tilt_offset", p.tilt_offset).get("gps", p.gps)
      .get("loops", p.loops)
      .get("odometry_sigma_floor_m", p.odometry_sigma_floor_m).get("odometry_sigma_per_m", p.odometry_sigma_per_m)
      .get("odometry_sigma_floor_rad", p.odometry_sigma_floor_rad)
      .get("odometry_sigma_rad_per_m", p.odometry_sigma_rad_per_m)
      .get("prior_sigma_m", p.prior_sigma_m).get("prior_sigma_yaw_rad", p.prior_sigma_yaw_rad)
      .get("prior_sigma_tilt_rad", p.prior_sigma_tilt_rad)
      .get("prior_sigma_tilt_rad_without_gravity", p.prior_sigma_tilt_rad_without_gravity)
      .get("tilt_offset_prior_deg", p.tilt_offset_prior_deg).get("tilt_offset_prior_rad", p.tilt_offset_prior_rad)
      .get("tilt_offset_observed_sigma_rad", p.tilt_offset_observed_sigma_rad)
      .get("window_keyframes", p.window_keyframes).get("moved_threshold_m", p.moved_threshold_m)
      .get("moved_threshold_rad", p.moved_threshold_rad).get("local_iterations", p.local_iterations)
      .get("global_every_keyframes", p.global_every_keyframes).get("global_iterations", p.global_iterations)
      .get("global_apply_after_keyframes", p.global_apply_after_keyframes)
      .get("gps_lever_arm", p.gps_lever_arm).get("gps_init_spread_m", p.gps_init_spread_m)
      .get("gps_sigma_floor_m", p.gps_sigma_floor_m).get("gps_gate_chi2", p.gps_gate_chi2)
      .get("gps_drift_per_m", p.gps_drift_per_m).get("gps_huber", p.gps_huber)
      .get("gps_gate_floor_m", p.gps_gate_floor_m).get("gps_reacquire_after", p.gps_reacquire_after)
      .get("heading_sigma_floor_rad", p.heading_sigma_floor_rad)
      .get("loop_cauchy", p.loop_cauchy).get("loop_gate_chi2", p.loop_gate_chi2)
      .get("loop_drift_per_m", p.loop_drift_per_m).get("loop_drift_rad_per_m", p.loop_drift_rad_per_m)
      .get("loop_retract_chi2", p.loop_retract_chi2)
      .get("merge_session_sigma_m", p.merge_session_sigma_m).get("merge_session_sigma_rad", p.merge_session_sigma_rad);
  s.checkNoUnknownKeys();
  if (p.mode != "incremental" && p.mode != "batch")
    throw config::ConfigError(s.path() + ".mode must be incremental or batch, not '" + p.mode + "'");
  if (p.tilt_offset_prior_rad.size() != 2)
    throw config::ConfigError(s.path() + ".tilt_offset_prior_rad needs 2 numbers [dx, dy] (rad)");
  if (p.gps_lever_arm.size() != 3)
    throw config::ConfigError(s.path() + ".gps_lever_arm needs 3 numbers [x, y, z] (m, body frame)");
  const std::pair<const char*, double> positive[] = {
      {"odometry_sigma_floor_m", p.odometry_sigma_floor_m}, {"odometry_sigma_floor_rad", p.odometry_sigma_floor_rad},
      {"prior_sigma_m", p.prior_sigma_m}, {"prior_sigma_yaw_rad", p.prior_sigma_yaw_rad},
      {"prior_sigma_tilt_rad", p.prior_sigma_tilt_rad},
      {"prior_sigma_tilt_rad_without_gravity", p.prior_sigma_tilt_rad_without_gravity},
      {"tilt_offset_prior_deg", p.tilt_offset_prior_deg},
      {"tilt_offset_observed_sigma_rad", p.tilt_offset_observed_sigma_rad}, {"moved_threshold_m", p.moved_threshold_m},
      {"moved_threshold_rad", p.moved_threshold_rad}, {"gps_sigma_floor_m", p.gps_sigma_floor_m},
      {"gps_gate_chi2", p.gps_gate_chi2}, {"gps_huber", p.gps_huber}, {"gps_init_spread_m", p.gps_init_spread_m},
      {"gps_gate_floor_m", p.gps_gate_floor_m},
      {"heading_sigma_floor_rad", p.heading_sigma_floor_rad},
      {"loop_gate_chi2", p.loop_gate_chi2}, {"loop_retract_chi2", p.loop_retract_chi2},
      {"merge_session_sigma_m", p.merge_session_sigma_m}, {"merge_session_sigma_rad", p.merge_session_sigma_rad}};
  for (const auto& [key, v] : positive)
    if (!(v > 0)) throw config::ConfigError(s.path() + "." + key + " must be positive");
  if (!(p.loop_cauchy >= 0)) throw config::ConfigError(s.path() + ".loop_cauchy must be positive, or 0 for no loss");
  if (p.window_keyframes < 2 || p.local_iterations < 1 || p.global_every_keyframes < 1 || p.global_iterations < 1 ||
      p.global_apply_after_keyframes < 1)
    throw config::ConfigError(s.path() + ": window_keyframes must be >= 2 and the iteration and keyframe counts >= 1");
  // Upper bounds: a count typed with extra digits must not make the back-end run for hours.
  if (p.window_keyframes > 10000 || p.local_iterations > 1000 || p.global_iterations > 10000 ||
      p.global_every_keyframes > 1000000 || p.global_apply_after_keyframes > 1000000)
    throw config::ConfigError(s.path() + ": window_keyframes at most 10000, local_iterations 1000, global_iterations "
                              "10000, global_every_keyframes and global_apply_after_keyframes 1000000");
  return p;
}

}  // namespace gcslam::graph
