// The pose graph on synthetic routes with known truth, and on a real 3D pose graph.
#include <gtest/gtest.h>

#include <cstdio>
#include <tuple>
#include <fstream>

#include "data_dir.hpp"
#include "gcslam/graph/g2o.hpp"
#include "gcslam/graph/graph.hpp"
#include "synthetic_route.hpp"

using namespace gcslam;
using namespace gcslam::graph;
using namespace gcslam::graph::testing;

namespace {

constexpr double kDeg = M_PI / 180;

struct HeightErrors {
  double rms = 0, worst = 0, end = 0;
};

HeightErrors heightErrors(const PoseGraph& g, const Route& r) {
  HeightErrors e;
  const auto traj = g.trajectory();
  for (size_t k = 0; k < traj.size(); ++k) {
    const double dz = traj[k].T.translation().z() - r.truth[k].translation().z();
    e.rms += dz * dz;
    e.worst = std::max(e.worst, std::abs(dz));
  }
  e.rms = std::sqrt(e.rms / traj.size());
  e.end = traj.back().T.translation().z() - r.truth.back().translation().z();
  return e;
}

double positionRmse(const PoseGraph& g, const Route& r) {
  const auto traj = g.trajectory();
  double s = 0;
  for (size_t k = 0; k < traj.size(); ++k) s += (traj[k].T.translation() - r.truth[k].translation()).squaredNorm();
  return std::sqrt(s / traj.size());
}

Params quiet() {
  Params p;
  p.gps = false;
  p.loops = false;
  return p;
}

}  // namespace

TEST(Graph, GravityAloneLevelsADriftingOdometry) {
  // 1.5 km on hills, the odometry pitching up by 2e-5 rad per metre: 16 m too low at the end
  // without gravity. The gravity factors alone (no GPS, no loops; the tilt-offset block off,
  // see the next test) keep the height.
  RouteOptions o;
  o.keyframes = 1500;
  const Route r = makeRoute(o);
  Params p = quiet();
  p.tilt_offset = false;
  PoseGraph without(p);
  feed(without, r, GravityFactors::Off);
  without.finish();
  PoseGraph with(p);
  feed(with, r, GravityFactors::On);
  with.finish();
  const HeightErrors a = heightErrors(without, r), b = heightErrors(with, r);
  std::printf("height error without gravity: rms %.2f m, worst %.2f m, end %.2f m; with: rms %.3f m, worst %.3f m, end %.3f m\n",
              a.rms, a.worst, a.end, b.rms, b.worst, b.end);
  // Measured: 16.1 m worst without; 0.114 m worst, 0.065 m at the end with.
  EXPECT_GT(a.worst, 10.0);
  EXPECT_LT(b.worst, 0.15);
  EXPECT_LT(std::abs(b.end), 0.1);
}

TEST(Graph, TiltOffsetIsRecoveredWithTurnsAndRestsOnItsPriorWhenStraight) {
  // A body-fixed tilt of (2, -1.5) mrad in the measured up (an accelerometer bias of about
  // 0.02 m/s^2). Circles of 200 m make it observable; on a straight, level road it is not, and
  // the block stays on its prior (0 +- 1 deg) instead of following the noise; the estimate from
  // the circles, carried as the prior's mean, levels the straight road.
  RouteOptions o;
  o.keyframes = 1200;
  o.pitch_drift_rad_per_m = 0;
  o.tilt_offset = Eigen::Vector2d(2e-3, -1.5e-3);
  o.yaw_rate = [](double) { return 2 * M_PI / 200.0; };
  const Route circles = makeRoute(o);
  PoseGraph g(quiet());
  const auto results = feed(g, circles);
  g.finish();
  const TiltOffset t = g.tiltOffset();
  int observed_at = -1;
  for (size_t k = 0; k < results.size() && observed_at < 0; ++k)
    if (!results[k].info.empty() && results[k].info[0].rfind("tilt offset observed", 0) == 0) observed_at = static_cast<int>(k);
  std::printf("circles: tilt offset %.3f %.3f mrad (true 2.000 -1.500), sigma %.3f %.3f mrad, observed at keyframe %d; "
              "height rms %.3f m\n",
              1e3 * t.d.x(), 1e3 * t.d.y(), 1e3 * t.sigma.x(), 1e3 * t.sigma.y(), observed_at, heightErrors(g, circles).rms);
  // Measured: (1.937, -1.560) mrad, sigma 0.278 mrad, observed at the first global solve
  // (applied at keyframe 110 to 130, about half a circle); height rms 0.038 m.
  ASSERT_TRUE(t.sigma_known);
  EXPECT_TRUE(t.observed);
  EXPECT_GT(observed_at, 0);
  EXPECT_LT(observed_at, 300);
  EXPECT_LT((t.d - o.tilt_offset).norm(), 0.15e-3);
  EXPECT_LT(t.sigma.maxCoeff(), 0.35e-3);
  EXPECT_LT(heightErrors(g, circles).rms, 0.06);

  o.yaw_rate = [](double) { return 0.0; };
  o.hill_amplitude_m = 0;
  o.seed = 2;
  const Route straight = makeRoute(o);
  PoseGraph s(quiet());
  feed(s, straight);
  s.finish();
  const TiltOffset ts = s.tiltOffset();
  const double end_held = heightErrors(s, straight).end;
  std::printf("straight: tilt offset %.3f %.3f mrad, sigma %.3f %.3f mrad (the data's own %.1f mrad); height at the end %.2f m\n",
              1e3 * ts.d.x(), 1e3 * ts.d.y(), 1e3 * ts.sigma.x(), 1e3 * ts.sigma.y(), 1e3 * ts.data_sigma, end_held);
  // Measured: held at (0, 0), sigma 17.0 mrad, the prior's (the data's own 77 mrad):
  // a free block would follow the noise by a few mrad (2 to 7 m at the end over 12 seeds). The
  // unobserved 1.5 mrad of pitch costs 1.7 m over the 1.2 km (1.55 to 2.07 m over 12 seeds), which the reported sigma allows.
  EXPECT_FALSE(ts.observed);
  EXPECT_EQ(ts.d, Eigen::Vector2d::Zero());
  EXPECT_GT(ts.sigma.minCoeff(), 0.95 * 1.0 * kDeg);
  EXPECT_GT(ts.data_sigma, 10e-3);
  EXPECT_NEAR(end_held, 1.5e-3 * 1200, 0.5);

  Params carried = quiet();
  carried.tilt_offset_prior_rad = {t.d.x(), t.d.y()};
  PoseGraph c(carried);
  feed(c, straight);
  c.finish();
  const double end_carried = heightErrors(c, straight).end;
  std::printf("straight with the circles' estimate as the prior's mean: height at the end %.3f m\n", end_carried);
  // Measured: -0.16 m (0.1 to 0.7 m over 8 seeds: the circles' 0.28 mrad sigma over 1.2 km).
  EXPECT_EQ(c.tiltOffset().d, t.d);
  EXPECT_LT(std::abs(end_carried), 1.0);
  EXPECT_LT(std::abs(end_carried), 0.5 * std::abs(end_held));
}

TEST(Graph, GpsAlignsTheMapToEnuAndRejectsBadFixes) {
  // Fixes every 5 keyframes in an ENU frame yawed by 0.8 rad and shifted; the yaw is fitted
  // once the route has spread over 20 m. A zero covariance, a NaN covariance and a fix 50 m off
  // are rejected and counted, and the trajectory stays on the truth.
  RouteOptions o;
  o.keyframes = 600;
  o.gps_every = 5;
  Route r = makeRoute(o);
  r.gps[40].cov_enu.setZero();
  r.gps[41].cov_enu(1, 1) = std::numeric_limits<double>::quiet_NaN();
  r.gps[42].p_enu.x() += 50;
  Params p = quiet();
  p.gps = true;
  PoseGraph g(p);
  const auto results = feed(g, r);
  g.finish();
  int rejected = 0;
  for (const auto& res : results) rejected += res.gps_rejected;
  const auto enu = g.enuAlignment();
  ASSERT_TRUE(enu.has_value());
  // The trajectory in ENU (through the fitted alignment) against the truth in ENU: what the
  // fixes constrain. (In the map frame, whose yaw the first pose's prior sets, the route may
  // turn about its start by the odometry's yaw uncertainty.)
  const auto traj = g.trajectory();
  auto enuOf = [](double yaw, const Eigen::Vector3d& t, const Eigen::Vector3d& p) -> Eigen::Vector3d {
    const double c = std::cos(yaw), s = std::sin(yaw);
    return Eigen::Vector3d(c * p.x() - s * p.y(), s * p.x() + c * p.y(), p.z()) + t;
  };
  double sum = 0;
  for (size_t k = 0; k < traj.size(); ++k)
    sum += (enuOf(enu->first, enu->second, traj[k].T.translation()) -
            enuOf(o.enu_yaw_rad, o.enu_offset, r.truth[k].translation())).squaredNorm();
  const double enu_rmse = std::sqrt(sum / traj.size());
  std::printf("GPS: yaw %.4f rad (true 0.8), offset %.2f %.2f %.2f; %lld fixes added, %lld rejected; ENU rmse %.3f m\n",
              enu->first, enu->second.x(), enu->second.y(), enu->second.z(), static_cast<long long>(g.counters().gps_added),
              static_cast<long long>(g.counters().gps_rejected), enu_rmse);
  EXPECT_NEAR(enu->first, o.enu_yaw_rad, 3e-3);
  EXPECT_EQ(g.counters().gps_rejected, 3);
  EXPECT_EQ(rejected, 3);
  EXPECT_EQ(g.counters().gps_added, static_cast<int64_t>(r.gps.size()) - 3);
  EXPECT_LT(enu_rmse, 0.05);
}

TEST(Graph, AWrongLoopIsRejectedOrRetractedAndTheMapDoesNotBend) {
  // A route that comes back on itself, with true loop closures and one that is 8 m wrong.
  RouteOptions o;
  o.keyframes = 900;
  o.yaw_rate = [](double) { return 2 * M_PI / 300.0; };
  o.loop_radius_m = 3.0;
  o.loop_min_separation = 150;
  Route r = makeRoute(o);
  ASSERT_GT(r.loops.size(), 10u);
  Route r_clean = r;
  LoopClosure wrong = r.loops[r.loops.size() / 2];
  wrong.T_from_to.translation() += Eigen::Vector3d(6, -5, 1);
  r.loops.push_back(wrong);
  Params p = quiet();
  p.loops = true;
  PoseGraph reference(p), with_wrong(p);
  feed(reference, r_clean);
  reference.finish();
  feed(with_wrong, r);
  with_wrong.finish();
  const auto& c = with_wrong.counters();
  std::printf("loops: %lld added, %lld rejected, %lld retracted; rmse %.3f m (%.3f m without the wrong loop)\n",
              static_cast<long long>(c.loops_added), static_cast<long long>(c.loops_rejected),
              static_cast<long long>(c.loops_retracted), positionRmse(with_wrong, r), positionRmse(reference, r));
  EXPECT_EQ(c.loops_rejected + c.loops_retracted, 1);
  EXPECT_EQ(reference.counters().loops_rejected + reference.counters().loops_retracted, 0);
  EXPECT_LT(std::abs(positionRmse(with_wrong, r) - positionRmse(reference, r)), 0.01);
}

TEST(Graph, IncrementalAgreesWithBatch) {
  // Odometry, gravity, GPS and loops: after the last global solve the incremental estimate is
  // the batch one.
  RouteOptions o;
  o.keyframes = 600;
  o.gps_every = 10;
  o.loop_radius_m = 3.0;
  o.loop_min_separation = 150;
  o.yaw_rate = [](double) { return 2 * M_PI / 300.0; };
  const Route r = makeRoute(o);
  Params p;
  PoseGraph incremental(p);
  feed(incremental, r);
  const auto before_finish = incremental.trajectory();
  incremental.finish();
  p.mode = "batch";
  PoseGraph batch(p);
  feed(batch, r);
  batch.finish();
  const auto a = incremental.trajectory(), b = batch.trajectory();
  ASSERT_EQ(a.size(), b.size());
  double worst = 0;
  for (size_t k = 0; k < a.size(); ++k) worst = std::max(worst, (a[k].T.translation() - b[k].T.translation()).norm());
  double worst_before = 0;
  for (size_t k = 0; k < a.size(); ++k)
    worst_before = std::max(worst_before, (before_finish[k].T.translation() - b[k].T.translation()).norm());
  std::printf("incremental vs batch: worst %.2e m (%.3f m before the final solve); cost %.6f vs %.6f\n", worst,
              worst_before, incremental.cost(), batch.cost());
  // The incremental estimate as it stands at the last keyframe, its last global solve applied:
  // within the 5 cm of the optimum (measured 9 mm).
  EXPECT_LT(worst_before, 0.05);
  // Measured: 1e-6 m apart, costs within 2e-9 of each other (both solved to the optimum; with
  // Ceres' default tolerances 1.4-2.4 mm apart).
  EXPECT_LT(worst, 5e-4);
  EXPECT_NEAR(incremental.cost(), batch.cost(), 1e-8 * batch.cost());
}

TEST(Graph, ARealPoseGraphEndsAtTheOptimumOfAStandardSolve) {
  // parking-garage.g2o (1,661 poses, 6,275 odometry and loop edges), fed pose by pose as a
  // robot would, incremental: after the final solve the file's chi2 is the one a single Ceres
  // solve of the whole file reaches. Measured: 1.2684 both (-0.0001 %). (With a Cauchy of scale
  // 1e6 standing in for "no loss", Ceres' rounding of each loop's cost stopped it 0.1 % above.)
  const auto file = gcslam::testdata::dataDir() / "pose_graphs/parking-garage.g2o";
  GCSLAM_REQUIRE_DATA(file);
  const G2oGraph g = readG2o(file);
  Params p = g2oParams();
  PoseGraph graph(p);
  replayG2o(g, graph);
  const double ours = g2oChi2(g, posesOf(graph)), reference = g2oChi2(g, solveG2oAtOnce(g));
  std::printf("parking-garage: chi2 %.6f incremental, %.6f one standard solve (%+.4f %%); %lld loops\n", ours, reference,
              100 * (ours - reference) / reference, static_cast<long long>(graph.counters().loops_added));
  EXPECT_EQ(graph.counters().loops_added, 4615);
  EXPECT_LT(reference, 1.27);  // the file's optimum; it starts at chi2 16,725
  EXPECT_NEAR(ours, reference, 1e-4 * reference);
}

TEST(Graph, AMalformedG2oFileIsNamedWithItsLine) {
  const auto dir = std::filesystem::temp_directory_path() / "gcslam_g2o_test";
  std::filesystem::create_directories(dir);
  const auto path = dir / "bad.g2o";
  {
    std::ofstream out(path);
    out << "VERTEX_SE3:QUAT 0 0 0 0 0 0 0 1\nEDGE_SE3:QUAT 0 1 1 0 0 0 0 0 1 1 0 0 0 0\n";
  }
  try {
    readG2o(path);
    FAIL() << "a truncated information matrix was accepted";
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("bad.g2o"), std::string::npos) << what;
    EXPECT_NE(what.find("bad.g2o:2:"), std::string::npos) << what;
    EXPECT_NE(what.find("information"), std::string::npos) << what;
  }
}

TEST(Graph, ASessionPlacedInASavedMapMovesIntoItsFrameAndItsAnchorsHoldItThere) {
  // The saved map's keyframes at the true poses (its frame is the truth's). The session's own
  // frame is elsewhere (turned 1 rad, 50 m away): its odometry starts there. At keyframe 100 two
  // matches place it; afterwards every 10th keyframe is matched onto the map.
  RouteOptions o;
  o.keyframes = 400;
  o.odometry_sigma_m = 0.01;
  const Route r = makeRoute(o);
  Eigen::Isometry3d S = Eigen::Isometry3d::Identity();
  S.linear() = Eigen::AngleAxisd(1.0, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  S.translation() = Eigen::Vector3d(50, -20, 2);
  auto run = [&](bool anchors) {
    PoseGraph g(quiet());
    g.localiseInMap();
    for (size_t k = 0; k < r.values.keyframes.size(); ++k) {
      NewValues v;
      Keyframe kf = r.values.keyframes[k];
      kf.T_odom_body = S * kf.T_odom_body;
      v.keyframes.push_back(kf);
      NewFactors f;
      f.gravity.push_back(r.gravity[k]);
      auto match = [&](size_t at, bool relocalising) {
        MapMatch m;
        m.keyframe_id = static_cast<int64_t>(at);
        m.map_keyframe_id = 1000 + static_cast<int64_t>(at);
        m.T_map_prior = r.truth[at];
        m.T_prior_body = Eigen::Isometry3d::Identity();
        m.covariance = Matrix6d::Identity() * 1e-4;
        m.relocalising = relocalising;
        if (relocalising) m.T_map_session = r.truth[at] * g.pose(static_cast<int64_t>(at))->inverse();
        return m;
      };
      if (k == 100) {
        EXPECT_STREQ(g.frameName(), "session");
        f.map_matches = {match(95, true), match(99, true)};
      } else if (anchors && k > 100 && k % 10 == 0) {
        f.map_matches = {match(k - 1, false)};
      }
      g.update(f, v);
    }
    g.finish();
    // After the placement (the keyframes before it carry the odometry's drift back to the start).
    const auto traj = g.trajectory();
    double s2 = 0;
    for (size_t k = 100; k < traj.size(); ++k) s2 += (traj[k].T.translation() - r.truth[k].translation()).squaredNorm();
    return std::make_tuple(positionRmse(g, r), std::sqrt(s2 / (traj.size() - 100)), g.counters().anchors_added);
  };
  const auto [with, with_after, added] = run(true);
  const auto [placed_only, placed_only_after, added_once] = run(false);
  std::printf("in the map's frame: rmse %.3f m (%.3f m after the placement) with %lld anchors; placed only %.3f m (%.3f)\n",
              with, with_after, static_cast<long long>(added), placed_only, placed_only_after);
  EXPECT_EQ(added, 2 + 29);
  EXPECT_EQ(added_once, 2);
  // Placed right: the whole session (before the placement too) is near the truth (measured 0.061 m:
  // 100 keyframes of 1 cm odometry noise back to the start), and the anchors keep it there
  // (0.02 m) while the odometry alone drifts away.
  EXPECT_LT(with, 0.08);
  EXPECT_LT(with_after, 0.03);
  EXPECT_LT(with_after, 0.25 * placed_only_after);
  // Before any match nothing moves: the graph stays in the session's own frame.
  PoseGraph g(quiet());
  g.localiseInMap();
  NewValues v;
  Keyframe kf = r.values.keyframes[0];
  kf.T_odom_body = S * kf.T_odom_body;
  v.keyframes.push_back(kf);
  g.update({}, v);
  EXPECT_STREQ(g.frameName(), "session");
  EXPECT_TRUE(g.pose(0)->isApprox(kf.T_odom_body, 1e-9));
  EXPECT_FALSE(g.mapFromSession());
}
