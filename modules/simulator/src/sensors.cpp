#include "gcslam/simulator/sensors.hpp"

#include <mrpt/topography/conversions.h>

#include <cmath>
#include <stdexcept>

#include "gcslam/common/se3.hpp"
#include "gcslam/common/time.hpp"

namespace gcslam::sim {

namespace {
constexpr double kDeg = M_PI / 180;

Eigen::Matrix3d smallRotation(std::mt19937& rng, double angle_rad) {
  std::normal_distribution<double> n(0, 1);
  Eigen::Vector3d axis(n(rng), n(rng), n(rng));
  if (axis.norm() < 1e-9) axis = Eigen::Vector3d::UnitX();
  return Eigen::AngleAxisd(angle_rad, axis.normalized()).toRotationMatrix();
}

}  // namespace

LidarParams LidarParams::noiseFree() {
  LidarParams p;
  p.range_sigma_m = 0;
  p.dropout_prob = 0;
  p.elevation_error_deg = 0;
  p.extrinsic_rot_error_deg = 0;
  p.extrinsic_trans_error_m = 0;
  p.T_body_lidar = {0, 0, 0, 0, 0, 0};
  p.min_range_m = 0.1;
  return p;
}

BeamLayout beamLayout(const std::string& model) {
  BeamLayout b;
  if (model == "vlp16" || model == "rs16") {
    // VLP-16 and RoboSense RS-LiDAR-16: 16 beams, -15 to +15 deg every 2 deg; 0.2 deg
    // horizontal resolution at 10 Hz (datasheets).
    for (int i = 0; i < 16; ++i) b.elevation_deg.push_back(-15.0 + 2.0 * i);
    b.columns = 1800;
  } else if (model == "hdl64") {
    // HDL-64E S2: 64 beams from -24.9 to +2 deg; lower block 0.5 deg apart, upper block 1/3 deg
    // (datasheet: 26.9 deg vertical FOV, ~0.4 deg resolution); 0.17 deg horizontal at 10 Hz.
    for (int i = 0; i < 32; ++i) b.elevation_deg.push_back(-24.9 + 0.5 * i);
    for (int i = 0; i < 32; ++i) b.elevation_deg.push_back(-8.33 + (10.33 / 31.0) * i);
    b.columns = 2083;
  } else {
    throw std::invalid_argument("unknown LiDAR model '" + model + "' (vlp16, rs16, hdl64)");
  }
  return b;
}

LidarSim::LidarSim(const LidarParams& p, uint32_t seed)
    : p_(p), layout_(beamLayout(p.model)), rng_(seed ^ 0x11da5u) {
  std::normal_distribution<double> n(0, 1);
  for (double e : layout_.elevation_deg) {
    elev_nominal_.push_back(e * kDeg);
    elev_true_.push_back((e + p.elevation_offset_deg + p.elevation_error_deg * n(rng_)) * kDeg);
  }
  if (p.T_body_lidar.size() != 6) throw std::invalid_argument("T_body_lidar needs 6 numbers: x y z roll pitch yaw");
  T_nominal_ = fromXyzRpyDeg(p.T_body_lidar);
  T_true_ = T_nominal_;
  T_true_.linear() = T_nominal_.linear() * smallRotation(rng_, p.extrinsic_rot_error_deg * kDeg);
  Eigen::Vector3d dt(n(rng_), n(rng_), n(rng_));
  T_true_.translation() += p.extrinsic_trans_error_m * dt.normalized();
}

std::vector<double> LidarSim::elevationErrorsDeg() const {
  std::vector<double> d;
  for (size_t r = 0; r < elev_true_.size(); ++r) d.push_back((elev_true_[r] - elev_nominal_[r]) / kDeg);
  return d;
}

LidarScan LidarSim::scan(const World& world, const SplineTrajectory& traj, double t0, int64_t utime0) {
  const int cols = layout_.columns, rings = static_cast<int>(elev_true_.size());
  const double sweep = 1.0 / p_.rate_hz;
  const size_t n = static_cast<size_t>(cols) * rings;
  origins_.resize(n);
  dirs_.resize(n);
  // Beam directions in the sensor frame: cos/sin of each ring's true and nominal elevation.
  std::vector<float> ce(rings), se(rings), cn(rings), sn(rings);
  for (int r = 0; r < rings; ++r) {
    ce[r] = static_cast<float>(std::cos(elev_true_[r]));
    se[r] = static_cast<float>(std::sin(elev_true_[r]));
    cn[r] = static_cast<float>(std::cos(elev_nominal_[r]));
    sn[r] = static_cast<float>(std::sin(elev_nominal_[r]));
  }
  std::vector<float> col_t(cols), caz(cols), saz(cols);
  for (int c = 0; c < cols; ++c) {
    // The head turns clockwise from facing backwards (azimuth pi), one turn per sweep; every
    // column is measured at its own time, so the sweep carries the motion distortion.
    const double frac = double(c) / cols, t = t0 + frac * sweep;
    col_t[c] = static_cast<float>(frac * sweep);
    const double az = M_PI - 2 * M_PI * frac;
    caz[c] = static_cast<float>(std::cos(az));
    saz[c] = static_cast<float>(std::sin(az));
    const Eigen::Isometry3d T_wl = traj.pose(t) * T_true_;
    const Eigen::Vector3f o = T_wl.translation().cast<float>();
    const Eigen::Matrix3f R = T_wl.linear().cast<float>();
    for (int r = 0; r < rings; ++r) {
      const size_t k = static_cast<size_t>(c) * rings + r;
      origins_[k] = o;
      dirs_[k] = R * Eigen::Vector3f(ce[r] * caz[c], ce[r] * saz[c], se[r]);
    }
  }
  world.cast(origins_, dirs_, static_cast<float>(p_.max_range_m), hits_);
  rays_ += static_cast<int64_t>(n);
  std::normal_distribution<double> noise(0, p_.range_sigma_m);
  std::uniform_real_distribution<double> u(0, 1);
  LidarScan s;
  s.utime = utime0;
  s.frame_id = p_.model;
  s.sweep_duration = static_cast<float>(sweep);
  s.num_rings = rings;
  s.T_body_lidar = T_nominal_;
  s.points.reserve(n);
  for (int c = 0; c < cols; ++c) {
    for (int r = 0; r < rings; ++r) {
      const Hit& h = hits_[static_cast<size_t>(c) * rings + r];
      if (h.range < 0) continue;
      const double refl = reflectance(h.material) * h.cos_incidence;
      // Weak returns (dark, grazing or far) are lost more often.
      const double p_loss = p_.dropout_prob + 0.3 * std::max(0.0, 1.0 - refl * 8.0) * (h.range / p_.max_range_m);
      const double draw = u(rng_);
      if (draw < p_loss) continue;
      const double range = h.range + (p_.range_sigma_m > 0 ? noise(rng_) : 0.0);
      if (range < p_.min_range_m || range > p_.max_range_m) continue;
      // The sensor reports the point along its own (nominal) beam calibration.
      LidarPoint q;
      q.x = static_cast<float>(range) * cn[r] * caz[c];
      q.y = static_cast<float>(range) * cn[r] * saz[c];
      q.z = static_cast<float>(range) * sn[r];
      // Intensity: reflectance times incidence, with +-2 % of jitter from the same draw.
      q.intensity = static_cast<float>(std::clamp(255.0 * refl * (0.98 + 0.04 * draw), 0.0, 255.0));
      q.ring = static_cast<int16_t>(r);
      q.t = col_t[c];
      s.points.push_back(q);
    }
  }
  return s;
}

ImuSim::ImuSim(const ImuParams& p, uint32_t seed) : p_(p), rng_(seed ^ 0x1a1au) {
  std::normal_distribution<double> n(0, 1);
  bg_ = p.gyro_turn_on_bias * Eigen::Vector3d(n(rng_), n(rng_), n(rng_));
  ba_ = p.accel_turn_on_bias * Eigen::Vector3d(n(rng_), n(rng_), n(rng_));
  sg_ = p.gyro_scale_error * Eigen::Vector3d(n(rng_), n(rng_), n(rng_));
  sa_ = p.accel_scale_error * Eigen::Vector3d(n(rng_), n(rng_), n(rng_));
  bg0_ = bg_;
  ba0_ = ba_;
}

ImuSample ImuSim::ideal(const SplineTrajectory& traj, double t, double gravity) {
  const BodyState st = traj.at(t);
  ImuSample s;
  s.angular_velocity = st.omega_body;
  // f_b = R_wb^T (a_w + g e_z): at rest the accelerometer reads +g along body up.
  s.specific_force = st.T_world_body.linear().transpose() * (st.a_world + Eigen::Vector3d(0, 0, gravity));
  return s;
}

ImuSample ImuSim::sample(const SplineTrajectory& traj, double t, int64_t utime_origin) {
  ImuSample s = ideal(traj, t, p_.gravity);
  std::normal_distribution<double> n(0, 1);
  const double dt = 1.0 / p_.rate_hz;
  // Bias random walk, then white noise with sigma = density * sqrt(rate).
  bg_ += p_.gyro_bias_rw * std::sqrt(dt) * Eigen::Vector3d(n(rng_), n(rng_), n(rng_));
  ba_ += p_.accel_bias_rw * std::sqrt(dt) * Eigen::Vector3d(n(rng_), n(rng_), n(rng_));
  const double sg = p_.gyro_noise * std::sqrt(p_.rate_hz), sa = p_.accel_noise * std::sqrt(p_.rate_hz);
  s.angular_velocity = s.angular_velocity.cwiseProduct(Eigen::Vector3d::Ones() + sg_) + bg_ +
                       sg * Eigen::Vector3d(n(rng_), n(rng_), n(rng_));
  s.specific_force = s.specific_force.cwiseProduct(Eigen::Vector3d::Ones() + sa_) + ba_ +
                     sa * Eigen::Vector3d(n(rng_), n(rng_), n(rng_));
  s.utime = utime_origin + secondsToUtime(t + p_.time_offset_s);
  s.frame_id = "body";
  return s;
}

WheelSim::WheelSim(const WheelParams& p, uint32_t seed) : p_(p), rng_(seed ^ 0x3ee1u) {
  std::normal_distribution<double> n(0, 1);
  scale_ = 1 + p.scale_error * n(rng_);
}

WheelOdom WheelSim::sample(const SplineTrajectory& traj, double t, int64_t utime_origin) {
  const BodyState st = traj.at(t);
  const Eigen::Vector3d v_b = st.T_world_body.linear().transpose() * st.v_world;
  const double horiz = st.v_world.head<2>().norm();
  const double grade = horiz > 0.1 ? st.v_world.z() / horiz : 0.0;
  std::normal_distribution<double> n(0, 1);
  WheelOdom w;
  w.utime = utime_origin + secondsToUtime(t);
  w.frame_id = "body";
  // Wheels slip on climbs: less distance than turned.
  const double slip = 1 - p_.slip_per_grade * std::max(0.0, grade);
  w.linear_velocity = Eigen::Vector3d(v_b.x() * scale_ * slip + (std::abs(v_b.x()) > 1e-3 ? p_.speed_noise * n(rng_) : 0), 0, 0);
  w.angular_velocity = Eigen::Vector3d(0, 0, st.omega_body.z() + p_.yaw_rate_noise * n(rng_));
  w.velocity_variance << p_.speed_noise * p_.speed_noise, 1e-4, 1e-4, 1e-2, 1e-2,
      p_.yaw_rate_noise * p_.yaw_rate_noise;
  return w;
}

GpsSim::GpsSim(const GpsParams& p, uint32_t seed) : p_(p), rng_(seed ^ 0x6b5u) {}

GpsFix GpsSim::sample(const World& world, const SplineTrajectory& traj, double t, int64_t utime_origin) {
  const Eigen::Isometry3d T = traj.pose(t);
  const Eigen::Vector3d ant = T * Eigen::Vector3d(p_.lever_arm.at(0), p_.lever_arm.at(1), p_.lever_arm.at(2));
  std::uniform_real_distribution<double> u(0, 1);
  std::normal_distribution<double> n(0, 1);
  // Sky view: under a canopy the fix is often lost and otherwise float; beside buildings
  // (urban canyon) float or single.
  FixType fix = FixType::Fixed;
  const double canopy = world.distanceToCanopy(ant.x(), ant.y());
  const double wall = world.distanceToBuilding(ant.x(), ant.y());
  if (p_.outages_under_trees && canopy < 0.5) fix = u(rng_) < 0.7 ? FixType::None : FixType::Float;
  else if (canopy < 4.0) fix = FixType::Float;
  if (wall < 6.0 && fix == FixType::Fixed) fix = u(rng_) < 0.5 ? FixType::Float : FixType::Single;
  GpsFix f;
  f.utime = utime_origin + secondsToUtime(t);
  f.frame_id = "gps";
  f.fix_type = fix;
  f.num_satellites = fix == FixType::None ? 3 : 12 + static_cast<int>(u(rng_) * 8);
  const double sh = fix == FixType::Fixed ? p_.fixed_sigma_m : fix == FixType::Float ? p_.float_sigma_m : p_.single_sigma_m;
  const double sv = sh * p_.vertical_factor;
  Eigen::Vector3d enu = ant + Eigen::Vector3d(sh * n(rng_), sh * n(rng_), sv * n(rng_));
  if (fix != FixType::Fixed && fix != FixType::None && u(rng_) < p_.multipath_prob)
    enu.head<2>() += p_.multipath_sigma_m * Eigen::Vector2d(n(rng_), n(rng_));
  f.cov_enu = Eigen::Vector3d(sh * sh, sh * sh, sv * sv).asDiagonal();
  // ENU -> ECEF by the rotation of the origin's local frame. (MRPT 2.5.8's ENUToGeocentric
  // disagrees with its own geodeticToENU_WGS84 by centimetres over 20 m; its geodetic <->
  // geocentric conversions are exact, so only this step is ours.)
  const mrpt::topography::TGeodeticCoords origin(p_.origin_lat_deg, p_.origin_lon_deg, p_.origin_alt_m);
  mrpt::math::TPoint3D ecef0;
  mrpt::topography::geodeticToGeocentric_WGS84(origin, ecef0);
  const double lat = p_.origin_lat_deg * kDeg, lon = p_.origin_lon_deg * kDeg;
  Eigen::Matrix3d R_ecef_enu;
  R_ecef_enu.col(0) << -std::sin(lon), std::cos(lon), 0;
  R_ecef_enu.col(1) << -std::sin(lat) * std::cos(lon), -std::sin(lat) * std::sin(lon), std::cos(lat);
  R_ecef_enu.col(2) << std::cos(lat) * std::cos(lon), std::cos(lat) * std::sin(lon), std::sin(lat);
  const Eigen::Vector3d e = Eigen::Vector3d(ecef0.x, ecef0.y, ecef0.z) + R_ecef_enu * enu;
  mrpt::topography::TGeodeticCoords geo;
  mrpt::topography::geocentricToGeodetic(mrpt::math::TPoint3D(e.x(), e.y(), e.z()), geo);
  f.latitude_deg = geo.lat.decimal_value;
  f.longitude_deg = geo.lon.decimal_value;
  f.altitude_m = geo.height;
  if (p_.dual_antenna && fix != FixType::None) {
    const Eigen::Vector3d x = T.linear().col(0);
    f.heading_enu_rad = std::atan2(x.y(), x.x()) + p_.heading_sigma_deg * kDeg * n(rng_);
    f.heading_sigma_rad = p_.heading_sigma_deg * kDeg;
  }
  return f;
}

}  // namespace gcslam::sim
