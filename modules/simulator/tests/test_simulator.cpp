#include <gtest/gtest.h>
#include <mrpt/topography/conversions.h>

#include <cmath>
#include <numeric>

#include "gcslam/common/so3.hpp"
#include "gcslam/common/trajectory.hpp"
#include "gcslam/simulator/simulator.hpp"

using namespace gcslam;
using namespace gcslam::sim;

namespace {

// A straight, level trajectory at constant velocity (the B-spline reproduces it exactly).
SplineTrajectory straightLine(double v, double yaw = 0) {
  std::vector<PoseSample> s;
  for (int k = 0; k < 100; ++k) {
    PoseSample p;
    p.t = 0.05 * k;
    p.p = Eigen::Vector3d(v * p.t * std::cos(yaw), v * p.t * std::sin(yaw), 1.0);
    p.ypr = Eigen::Vector3d(yaw, 0, 0);
    s.push_back(p);
  }
  return SplineTrajectory(s, 0.05);
}


}  // namespace

TEST(Simulator, NoiseFreeImuIntegratesToTheGroundTruth) {
  // 10 s of the demo route in motion (turns, hills), 400 Hz ideal IMU, integrated from the true
  // initial state: within 1 cm and 0.01 deg of the ground truth.
  auto p = ScenarioParams::preset("demo");
  p.world.trees_per_ha = p.world.bushes_per_ha = 0;  // the world does not matter here
  Simulator s(p);
  const auto& traj = s.trajectory();
  const double t0 = traj.startTime() + 15.0, T = 10.0, dt = 1.0 / 400;
  const double g = 9.80665;
  BodyState st = traj.at(t0);
  Eigen::Matrix3d R = st.T_world_body.linear();
  Eigen::Vector3d v = st.v_world, pos = st.T_world_body.translation();
  const Eigen::Vector3d gw(0, 0, -g);
  ImuSample prev = ImuSim::ideal(traj, t0, g);
  double max_speed = 0;
  for (int k = 0; k < static_cast<int>(T / dt); ++k) {
    const double t1 = t0 + (k + 1) * dt;
    const ImuSample next = ImuSim::ideal(traj, t1, g);
    const Eigen::Vector3d a0 = R * prev.specific_force + gw;
    const Eigen::Matrix3d R1 = R * expSO3(0.5 * (prev.angular_velocity + next.angular_velocity) * dt);
    const Eigen::Vector3d a1 = R1 * next.specific_force + gw;
    pos += v * dt + dt * dt / 6 * (2 * a0 + a1);
    v += 0.5 * dt * (a0 + a1);
    R = R1;
    prev = next;
    max_speed = std::max(max_speed, v.norm());
  }
  const Eigen::Isometry3d truth = traj.pose(t0 + T);
  EXPECT_GT(max_speed, 1.0) << "the segment must be in motion";
  EXPECT_LT((pos - truth.translation()).norm(), 0.01);
  EXPECT_LT(rotationAngle(R.transpose() * truth.linear()) * 180 / M_PI, 0.01);
}

TEST(Simulator, RayAgainstKnownPlanesGivesAnalyticRange) {
  auto world = makeBoxWorld({{{10, -50, -5}, {11, 50, 20}, Material::Building}}, 0.0);
  std::vector<Eigen::Vector3f> o = {{0, 0, 1}}, d;
  for (double a : {0.0, 0.3, -0.6}) d.emplace_back(float(std::cos(a)), float(std::sin(a)), 0.0f);
  const double e = -20 * M_PI / 180;  // down to the ground plane z = 0
  d.emplace_back(float(std::cos(e)), 0.0f, float(std::sin(e)));
  d.emplace_back(0.0f, 0.0f, 1.0f);  // up: nothing
  std::vector<Hit> hits;
  world->cast(o, d, 200.0f, hits);
  EXPECT_NEAR(hits[0].range, 10.0, 1e-4);
  EXPECT_NEAR(hits[1].range, 10.0 / std::cos(0.3), 1e-4);
  EXPECT_NEAR(hits[2].range, 10.0 / std::cos(0.6), 1e-4);
  EXPECT_NEAR(hits[3].range, 1.0 / std::sin(-e), 1e-4);
  EXPECT_EQ(hits[0].material, Material::Building);
  EXPECT_NEAR(hits[1].cos_incidence, std::cos(0.3), 1e-5);
  EXPECT_LT(hits[4].range, 0);
}

TEST(Simulator, PerPointTimesAndMotionDistortion) {
  // Moving at 5 m/s towards a wall at x = 20: a point seen at time t lies at
  // x = 20 - x_body(t), so x + v t is the same for every wall point, and the time of a point
  // follows its azimuth (clockwise from the back over one sweep).
  auto world = makeBoxWorld({{{20, -100, -50}, {21, 100, 50}, Material::Building}}, -100.0);
  const double v = 5.0;
  const auto traj = straightLine(v);
  LidarSim lidar(LidarParams::noiseFree(), 1);
  const double t0 = 1.0;
  const LidarScan s = lidar.scan(*world, traj, t0, 0);
  ASSERT_GT(s.points.size(), 1000u);
  const double x0 = 20 - v * t0;
  int wall = 0;
  for (const auto& p : s.points) {
    const double az = std::atan2(p.y, p.x);
    double frac = (M_PI - az) / (2 * M_PI);
    EXPECT_NEAR(p.t, frac * 0.1, 0.1 / 1800 + 1e-6);
    if (p.x > 10) {
      ++wall;
      EXPECT_NEAR(p.x + v * p.t, x0, 2e-3);
    }
    EXPECT_GE(p.ring, 0);
    EXPECT_LT(p.ring, 16);
  }
  EXPECT_GT(wall, 500);
  // The sweep really is distorted: the wall seen at the start and at the end of the forward
  // half differs by v * (time apart).
  float tmin = 1, tmax = 0;
  for (const auto& p : s.points)
    if (p.x > 10) {
      tmin = std::min(tmin, p.t);
      tmax = std::max(tmax, p.t);
    }
  EXPECT_GT(v * (tmax - tmin), 0.1);
}

TEST(Simulator, ElevationAndExtrinsicErrorsAreApplied) {
  LidarParams p;  // defaults: 0.05 deg per-ring elevation error, 0.1 deg / 1 cm extrinsic error
  LidarSim lidar(p, 7);
  const Eigen::Isometry3d d = lidar.nominalExtrinsic().inverse() * lidar.trueExtrinsic();
  EXPECT_NEAR(rotationAngle(d.linear()) * 180 / M_PI, 0.1, 1e-6);
  EXPECT_NEAR((lidar.trueExtrinsic().translation() - lidar.nominalExtrinsic().translation()).norm(), 0.01, 1e-9);
  // A flat floor 1 m below the body, static, without range noise or dropouts, so that only the
  // calibration errors move the points. Heights of the floor points in the body frame, through
  // the nominal extrinsic or another.
  auto world = makeBoxWorld({}, 0.0);
  const auto traj = straightLine(0.0);
  auto floorHeights = [&](const LidarParams& lp, const Eigen::Isometry3d* T_body_lidar) {
    LidarSim sim(lp, 7);
    const LidarScan s = sim.scan(*world, traj, 1.0, 0);
    const Eigen::Isometry3d T = T_body_lidar ? *T_body_lidar : sim.nominalExtrinsic();
    std::vector<std::vector<double>> by_ring(16);
    for (const auto& q : s.points) by_ring[q.ring].push_back((T * Eigen::Vector3d(q.x, q.y, q.z)).z() + 1.0);
    return by_ring;
  };
  auto worst = [](const std::vector<std::vector<double>>& by_ring) {
    double w = 0;
    for (const auto& r : by_ring)
      for (double e : r) w = std::max(w, std::abs(e));
    return w;
  };
  LidarParams clean = p;
  clean.range_sigma_m = 0;
  clean.dropout_prob = 0;
  // No error at all: every floor point on the floor (measured: within float rounding).
  LidarParams none = clean;
  none.elevation_error_deg = none.extrinsic_rot_error_deg = none.extrinsic_trans_error_m = 0;
  EXPECT_LT(worst(floorHeights(none, nullptr)), 1e-4);
  // The extrinsic error alone: through the nominal extrinsic the floor tilts (measured 0.102 m
  // at the far end of the flattest ring), through the true one it is flat again.
  LidarParams ext = clean;
  ext.elevation_error_deg = 0;
  LidarSim ext_sim(ext, 7);
  const Eigen::Isometry3d T_true = ext_sim.trueExtrinsic();
  EXPECT_GT(worst(floorHeights(ext, nullptr)), 0.09);
  EXPECT_LT(worst(floorHeights(ext, &T_true)), 1e-4);
  // The elevation error alone: each ring is a cone whose points stay at one height on a flat
  // floor, but the rings' heights differ (the range is the true beam's, the point is put on the
  // nominal one); measured with seed 7: the worst of the 8 floor rings 0.0142 m off, the points
  // of a ring at one height to float rounding.
  LidarParams elev = clean;
  elev.extrinsic_rot_error_deg = elev.extrinsic_trans_error_m = 0;
  const auto rings = floorHeights(elev, nullptr);
  double worst_ring = 0;
  int floor_rings = 0;
  for (const auto& r : rings) {
    if (r.size() < 100) continue;
    ++floor_rings;
    const double mean = std::accumulate(r.begin(), r.end(), 0.0) / r.size();
    double spread = 0;
    for (double e : r) spread = std::max(spread, std::abs(e - mean));
    EXPECT_LT(spread, 1e-4);
    worst_ring = std::max(worst_ring, std::abs(mean));
  }
  EXPECT_EQ(floor_rings, 8);
  EXPECT_GT(worst_ring, 0.012);
}

// A common elevation offset: every ring's true elevation is the nominal one plus the offset (and
// its own error); a floor ring at horizontal range h lies h tan(offset) too low, and the truth
// reports the rings' mean error and their scatter.
TEST(Simulator, ACommonElevationOffsetLowersEveryRingAndIsReportedAsTruth) {
  LidarParams p = LidarParams::noiseFree();
  p.elevation_offset_deg = 0.2;
  LidarSim lidar(p, 7);
  for (double e : lidar.elevationErrorsDeg()) EXPECT_NEAR(e, 0.2, 1e-9);
  auto world = makeBoxWorld({}, 0.0);
  const LidarScan s = lidar.scan(*world, straightLine(0.0), 1.0, 0);
  int floor = 0;
  for (const auto& q : s.points) {
    if (q.z > -0.5) continue;  // the floor 1 m below
    // The true beam (0.2 deg higher) meets the floor at the measured range; the point is put on
    // the nominal beam: z = -r sin(e_true - 0.2 deg) with r sin(e_true) = -1.
    const double r = std::sqrt(double(q.x) * q.x + double(q.y) * q.y + double(q.z) * q.z);
    const double e_true = std::asin(-1.0 / r);
    EXPECT_NEAR(q.z, r * std::sin(e_true - 0.2 * M_PI / 180), 1e-4);
    ++floor;
  }
  EXPECT_GT(floor, 1000);
  auto sp = ScenarioParams::preset("demo");
  sp.duration_s = 1.0;
  sp.lidar.elevation_offset_deg = 0.2;
  sp.lidar.elevation_error_deg = 0.1;
  Simulator sim(sp);
  const auto truth = sim.truth();
  const auto errs = sim.lidar().elevationErrorsDeg();
  double mean = 0;
  for (double e : errs) mean += e / errs.size();
  EXPECT_NEAR(truth.at("elevation_offset_deg"), mean, 1e-12);
  EXPECT_NEAR(truth.at("elevation_offset_deg"), 0.2, 0.1);  // 16 rings of 0.1 deg: sd 0.025
  EXPECT_GT(truth.at("elevation_ring_rms_deg"), 0.03);
  EXPECT_LT(truth.at("elevation_ring_rms_deg"), 0.2);
}

TEST(Simulator, SameSeedSameOutputOtherSeedDifferent) {
  auto p = ScenarioParams::preset("demo");
  p.duration_s = 2.0;
  auto run = [&](uint32_t seed) {
    p.seed = seed;
    Simulator s(p);
    std::vector<double> sig;
    while (auto e = s.next()) {
      if (auto* sc = std::get_if<LidarScan>(&*e)) {
        sig.push_back(static_cast<double>(sc->points.size()));
        for (size_t i = 0; i < sc->points.size(); i += 97) sig.push_back(sc->points[i].x);
      } else if (auto* imu = std::get_if<ImuSample>(&*e)) {
        sig.push_back(imu->specific_force.x());
      } else if (auto* g = std::get_if<GpsFix>(&*e)) {
        sig.push_back(g->latitude_deg);
      }
    }
    return sig;
  };
  const auto a = run(3), b = run(3), c = run(4);
  ASSERT_GT(a.size(), 1000u);
  EXPECT_EQ(a, b);
  EXPECT_NE(a, c);
}

TEST(Simulator, SessionsOfOneWorldSeedShareTheWorldFrameAndDifferInNoise) {
  // Two sessions of world 5: the whole route with sensor seed 5, and one starting 40 s into it
  // with sensor seed 9. Their truths agree at equal times; their sensors do not.
  auto p = ScenarioParams::preset("demo");
  p.seed = 5;
  const Simulator whole(p);
  p.seed = 9;
  p.world_seed = 5;
  p.start_s = 40;
  p.duration_s = 5;
  Simulator later(p);
  const auto a = whole.groundTruthAtImuRate(), b = later.groundTruthAtImuRate();
  ASSERT_GT(b.size(), 400u);
  EXPECT_EQ(b.front().utime - a.front().utime, 40'000'000);
  EXPECT_NEAR(static_cast<double>(b.back().utime - b.front().utime), 5e6, 1e4);
  size_t compared = 0;
  for (const auto& pb : b) {
    const auto it = std::find_if(a.begin(), a.end(), [&](const StampedPose& pa) { return pa.utime == pb.utime; });
    if (it == a.end()) continue;
    EXPECT_LT((it->T.translation() - pb.T.translation()).norm(), 1e-9);
    ++compared;
  }
  EXPECT_EQ(compared, b.size());
  // The same world: the same distances to its surfaces.
  std::vector<Eigen::Vector3d> probes;
  for (int i = 0; i < 20; ++i) probes.push_back(b.front().T.translation() + Eigen::Vector3d(i - 10, 0.5 * i - 3, 0.2 * i));
  const auto da = whole.world().distanceToSurface(probes, 50), db = later.world().distanceToSurface(probes, 50);
  EXPECT_EQ(da, db);
  EXPECT_TRUE(std::any_of(da.begin(), da.end(), [](double d) { return std::isfinite(d); }));
  // Other noise: the first IMU sample of the later session is not the whole route's at that time.
  std::optional<ImuSample> first;
  while (auto e = later.next())
    if (auto* imu = std::get_if<ImuSample>(&*e)) { first = *imu; break; }
  ASSERT_TRUE(first);
  auto q = ScenarioParams::preset("demo");
  q.seed = 5;
  q.start_s = 40;
  q.duration_s = 5;
  Simulator same_noise(q);
  std::optional<ImuSample> other;
  while (auto e = same_noise.next())
    if (auto* imu = std::get_if<ImuSample>(&*e)) { other = *imu; break; }
  ASSERT_TRUE(other);
  EXPECT_EQ(first->utime, other->utime);
  EXPECT_NE(first->specific_force.x(), other->specific_force.x());
  // A start beyond the route is refused, naming it.
  p.start_s = 1e6;
  try {
    Simulator s(p);
    FAIL() << "a start beyond the route was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("start"), std::string::npos) << e.what();
  }
}

TEST(Simulator, ParkIsAClosedLoopOfAtLeast3kmWithoutRevisits) {
  auto p = ScenarioParams::preset("park");
  Simulator s(p);
  const auto gt = s.groundTruthAtScans();
  EXPECT_GE(pathLength(gt), 3000.0);
  EXPECT_LT((gt.back().T.translation() - gt.front().T.translation()).norm(), 0.5);
  // Inside 1000 m x 500 m.
  double min_x = 1e9, max_x = -1e9, min_y = 1e9, max_y = -1e9;
  for (const auto& q : gt) {
    min_x = std::min(min_x, q.T.translation().x());
    max_x = std::max(max_x, q.T.translation().x());
    min_y = std::min(min_y, q.T.translation().y());
    max_y = std::max(max_y, q.T.translation().y());
  }
  EXPECT_GT(max_x - min_x, 800);
  EXPECT_LT(max_x - min_x, 1000);
  EXPECT_LT(max_y - min_y, 500);
  // No revisit: points more than 100 m apart along the route stay more than 15 m apart
  // (except where the loop closes).
  std::vector<std::pair<double, Eigen::Vector2d>> pts;
  double d = 0;
  for (size_t i = 0; i < gt.size(); ++i) {
    if (i) d += (gt[i].T.translation() - gt[i - 1].T.translation()).norm();
    if (pts.empty() || d - pts.back().first >= 5) pts.push_back({d, gt[i].T.translation().head<2>()});
  }
  const double L = d;
  double closest = 1e9;
  for (size_t i = 0; i < pts.size(); ++i)
    for (size_t j = i + 1; j < pts.size(); ++j) {
      const double along = pts[j].first - pts[i].first;
      if (along < 100 || L - along < 100) continue;
      closest = std::min(closest, (pts[i].second - pts[j].second).norm());
    }
  EXPECT_GT(closest, 15.0);
  // Grades of rolling hills: the steepest stretch over 20 m is 3-15 %.
  double max_grade = 0;
  for (size_t i = 0, j = 0; i < gt.size(); i += 10) {
    while (j < gt.size() && (gt[j].T.translation() - gt[i].T.translation()).head<2>().norm() < 20) ++j;
    if (j >= gt.size()) break;
    const Eigen::Vector3d a = gt[i].T.translation(), b = gt[j].T.translation();
    max_grade = std::max(max_grade, std::abs(b.z() - a.z()) / (b - a).head<2>().norm());
  }
  EXPECT_GT(max_grade, 0.03);
  EXPECT_LT(max_grade, 0.15);
}

TEST(Simulator, ARouteTooLongForItsExtentIsRefusedNotShortened) {
  RouteParams r;  // the park's loop: 3.1 km in 940 m x 440 m
  r.shape = "loop";
  r.length_m = 8100;
  try {
    makeRoute(r);
    FAIL() << "an 8.1 km loop in 940 m x 440 m was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("8100 m does not fit"), std::string::npos) << e.what();
  }
  // Enlarged, as bench/soak.sh does for the hour, a 7.3 km loop is as long as asked.
  r.extent_x = 1340;
  r.extent_y = 640;
  r.length_m = 7300;
  EXPECT_NEAR(makeRoute(r).length(), 7300, 7.3);
}

TEST(Simulator, UrbanRevisitsAStreet) {
  Simulator s(ScenarioParams::preset("urban"));
  const auto gt = s.groundTruthAtScans();
  EXPECT_NEAR(pathLength(gt), 700, 30);
  // Two moments far apart in time at nearly the same place.
  double best = 1e9;
  for (size_t i = 0; i < gt.size(); i += 5)
    for (size_t j = i + 300; j < gt.size(); j += 5)
      best = std::min(best, (gt[i].T.translation() - gt[j].T.translation()).head<2>().norm());
  EXPECT_LT(best, 6.0);
}

TEST(Simulator, GpsFixesAreTheAntennaInWgs84) {
  auto p = ScenarioParams::preset("demo");
  p.gps.fixed_sigma_m = p.gps.float_sigma_m = p.gps.single_sigma_m = 0;
  p.gps.multipath_prob = 0;
  p.gps.outages_under_trees = false;
  p.duration_s = 20;
  Simulator s(p);
  int n = 0;
  const mrpt::topography::TGeodeticCoords origin(p.gps.origin_lat_deg, p.gps.origin_lon_deg, p.gps.origin_alt_m);
  while (auto e = s.next()) {
    auto* f = std::get_if<GpsFix>(&*e);
    if (!f) continue;
    mrpt::math::TPoint3D enu;
    mrpt::topography::geodeticToENU_WGS84({f->latitude_deg, f->longitude_deg, f->altitude_m}, enu, origin);
    const double t = (f->utime - p.start_utime) * 1e-6;
    const Eigen::Vector3d ant = s.trajectory().pose(t) * Eigen::Vector3d(0, 0, 0.5);
    EXPECT_LT((Eigen::Vector3d(enu.x, enu.y, enu.z) - ant).norm(), 2e-3);
    ASSERT_TRUE(f->heading_enu_rad.has_value());
    ++n;
  }
  EXPECT_GE(n, 90);  // 5 Hz for 20 s
}

TEST(Simulator, ConfigIsStrict) {
  auto c = config::Config::fromText("simulator:\n  lidar:\n    modle: vlp16\n", "t");
  EXPECT_THROW(ScenarioParams::fromYaml(c.section("simulator"), "demo"), config::ConfigError);
  auto d = config::Config::fromText("simulator:\n  imu:\n    rate_hz: 400\n  seed: 9\n", "t");
  const auto p = ScenarioParams::fromYaml(d.section("simulator"), "farm");
  EXPECT_EQ(p.imu.rate_hz, 400);
  EXPECT_EQ(p.seed, 9u);
  EXPECT_EQ(p.lidar.model, "rs16");
  EXPECT_THROW(ScenarioParams::preset("moon"), std::invalid_argument);
  const auto spec = parseSimSpec("sim:park?seed=3&duration=60");
  ASSERT_TRUE(spec);
  EXPECT_EQ(spec->scenario, "park");
  EXPECT_EQ(*spec->seed, 3u);
  EXPECT_DOUBLE_EQ(*spec->duration_s, 60);
  EXPECT_FALSE(spec->world_seed || spec->start_s);
  const auto both = parseSimSpec("sim:urban?seed=4&world_seed=7&start=120.5");
  ASSERT_TRUE(both);
  EXPECT_EQ(*both->world_seed, 7u);
  EXPECT_DOUBLE_EQ(*both->start_s, 120.5);
  ScenarioParams q = ScenarioParams::preset("urban");
  both->applyTo(q);
  EXPECT_EQ(q.seed, 4u);
  EXPECT_EQ(q.worldSeed(), 7u);
  EXPECT_FALSE(parseSimSpec("park.rawlog"));
  EXPECT_THROW(parseSimSpec("sim:park?speed=3"), std::invalid_argument);
  EXPECT_THROW(parseSimSpec("sim:park?start=-1"), std::invalid_argument);
  try {
    parseSimSpec("sim:park?world_seed=x");
    ADD_FAILURE() << "world_seed=x was accepted";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("world_seed"), std::string::npos) << e.what();
  }
}

TEST(World, DistanceToSurfaceOfKnownShapes) {
  // One 2 x 4 x 3 m block on flat ground.
  const auto w = makeBoxWorld({{{10, -2, 0}, {12, 2, 3}, Material::Building}}, 0.0);
  const auto d = w->distanceToSurface({{0, 0, 1.0}, {9.5, 0, 1.5}, {11, 0, 3.4}, {11, 0, 1.5}, {0, 0, 40}}, 5.0);
  EXPECT_NEAR(d[0], 1.0, 1e-4);   // above the ground
  EXPECT_NEAR(d[1], 0.5, 1e-4);   // in front of the block's face
  EXPECT_NEAR(d[2], 0.4, 1e-4);   // above its roof
  EXPECT_NEAR(d[3], 1.0, 1e-4);   // inside: 1 m to the nearest face
  EXPECT_TRUE(std::isinf(d[4]));  // nothing within 5 m
}
