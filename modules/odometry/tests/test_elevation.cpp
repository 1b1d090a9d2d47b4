// The elevation-offset self-calibration: the geometry, one pair of simulated scans, and the
// estimator over a route.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "gcslam/common/elevation.hpp"
#include "gcslam/odometry/elevation.hpp"
#include "gcslam/odometry/flat_grid.hpp"
#include "gcslam/odometry/local_map.hpp"
#include "gcslam/odometry/odometry.hpp"
#include "gcslam/simulator/simulator.hpp"

using namespace gcslam;
using namespace gcslam::odometry;

namespace {

constexpr double kDeg = M_PI / 180;

/// A sweep of `lidar` starting at t [s], de-skewed with the true motion to the LiDAR at t: the
/// points as a perfect odometry would hold them.
std::vector<LidarPoint> deskewedScan(sim::LidarSim& lidar, const sim::Simulator& s, double t) {
  LidarScan scan = lidar.scan(s.world(), s.trajectory(), t, 0);
  const Eigen::Isometry3d T0 = s.trajectory().pose(t) * lidar.trueExtrinsic();
  for (auto& q : scan.points) {
    const Eigen::Isometry3d Tt = s.trajectory().pose(t + q.t) * lidar.trueExtrinsic();
    const Eigen::Vector3f p = ((T0.inverse() * Tt) * Eigen::Vector3d(q.x, q.y, q.z)).cast<float>();
    q.x = p.x(), q.y = p.y(), q.z = p.z();
  }
  return scan.points;
}

/// The time after `t` [s] at which the body is `d` metres (straight line) from where it was at t.
double timeAtDistance(const sim::Simulator& s, double t, double d) {
  const Eigen::Vector3d p0 = s.trajectory().pose(t).translation();
  double u = t;
  while ((s.trajectory().pose(u).translation() - p0).norm() < d) u += 0.01;
  return u;
}

}  // namespace

TEST(Elevation, TheDerivativeIsTheRaisedPointsMotionAndRaisingKeepsRangeAndAzimuth) {
  for (const Eigen::Vector3f& p :
       {Eigen::Vector3f(20, 5, -1.8), Eigen::Vector3f(-3, 7, 2), Eigen::Vector3f(0.5, -40, -4)}) {
    std::vector<Eigen::Vector3f> v{p};
    const double a = 0.3 * kDeg;
    raiseElevation(v, a);
    EXPECT_NEAR(v[0].norm(), p.norm(), 1e-4);
    EXPECT_NEAR(std::atan2(v[0].y(), v[0].x()), std::atan2(p.y(), p.x()), 1e-6);
    const double e0 = std::atan2(p.z(), std::hypot(p.x(), p.y())),
                 e1 = std::atan2(v[0].z(), std::hypot(v[0].x(), v[0].y()));
    EXPECT_NEAR(e1 - e0, a, 1e-6);
    const Eigen::Vector3d first_order = p.cast<double>() + a * elevationDerivative(p.cast<double>());
    EXPECT_LT((first_order - v[0].cast<double>()).norm(), 0.5 * p.norm() * a * a + 1e-4);
  }
}

// Pairs of HDL-64E sweeps of the simulated urban 12 m apart, every ring `offset` too low: each
// pair measures the offset, from a relative pose that is itself off by centimetres and a tenth of
// a degree, as the odometry's would be. One pair scatters by about 0.03 deg (the range offset
// fitted with it costs that precision); six agree within 0.015 deg.
TEST(Elevation, TheFlatGridFindsTheNeighboursTheTreeFinds) {
  // Ground-like clouds (dense near the origin, sparse far out, a tight cluster, points on the
  // bounding box's edges) and a wide one whose cells the grid has to enlarge; queries inside,
  // outside and on the edges. The grid's neighbours are the k-d tree's over (x, y, 0).
  std::mt19937 rng(7);
  std::normal_distribution<float> near(0.f, 3.f), far(0.f, 30.f), tight(0.f, 0.02f);
  std::uniform_real_distribution<float> height(-2.f, -1.5f), wide(-3000.f, 3000.f);
  for (int variant = 0; variant < 2; ++variant) {
    std::vector<Eigen::Vector3f> pts;
    for (int i = 0; i < 3000; ++i) pts.emplace_back(near(rng), near(rng), height(rng));
    for (int i = 0; i < 1500; ++i) pts.emplace_back(far(rng), far(rng), height(rng));
    for (int i = 0; i < 200; ++i) pts.emplace_back(5 + tight(rng), -4 + tight(rng), height(rng));
    if (variant == 1)
      for (int i = 0; i < 2000; ++i) pts.emplace_back(wide(rng), wide(rng), height(rng));
    std::vector<Eigen::Vector3f> flat;
    for (const auto& q : pts) flat.emplace_back(q.x(), q.y(), 0.f);
    const PointTree tree(flat);
    for (const float radius : {0.05f, 0.3f, 0.6f, 2.5f}) {
      const FlatGrid grid(pts, radius / (variant + 1));
      std::vector<Eigen::Vector2f> queries;
      for (int i = 0; i < 400; ++i) queries.emplace_back(near(rng), near(rng));
      for (int i = 0; i < 200; ++i) queries.emplace_back(far(rng) * 3, far(rng) * 3);
      for (int i = 0; i < 50; ++i) queries.emplace_back(5 + tight(rng), -4 + tight(rng));
      for (int i = 0; i < 50; ++i) queries.emplace_back(pts[i].x() + radius, pts[i].y());  // at the bound
      int found_one = 0, found_many = 0, found_more = 0;
      for (const auto& qq : queries) {
        const Eigen::Vector3f q(qq.x(), qq.y(), 0.f);
        const int t1 = tree.nearestIndex(q, radius), g1 = grid.nearest(q.x(), q.y(), radius);
        ASSERT_EQ(t1 < 0, g1 < 0) << "at (" << q.x() << ", " << q.y() << "), radius " << radius;
        if (t1 >= 0) {
          // The same point, or one as near (a tie).
          EXPECT_EQ((flat[t1] - q).squaredNorm(), (flat[g1] - q).squaredNorm());
          ++found_one;
        }
        std::vector<int> ti;
        std::vector<Eigen::Vector3f> gp;
        const int tn = tree.nearestIndices(q, kMaxNeighbours, radius, &ti);
        ASSERT_EQ(tn, grid.nearest(q.x(), q.y(), kMaxNeighbours, radius, &gp));
        std::vector<Eigen::Vector3f> tp;
        for (const int i : ti) tp.push_back(pts[i]);
        const auto less = [](const Eigen::Vector3f& a, const Eigen::Vector3f& b) {
          return std::lexicographical_compare(a.data(), a.data() + 3, b.data(), b.data() + 3);
        };
        std::sort(tp.begin(), tp.end(), less);
        std::sort(gp.begin(), gp.end(), less);
        EXPECT_EQ(tp, gp);
        found_many += tn > 1;
        found_more += tn == kMaxNeighbours;  // more were within the radius: some were left out
      }
      EXPECT_GT(found_one, 100) << "radius " << radius;  // the test tests something
      if (radius >= 0.3f) {
        EXPECT_GT(found_many, 100) << "radius " << radius;
      }
      if (radius >= 0.6f) {
        EXPECT_GT(found_more, 100) << "radius " << radius;  // the selection among more than k
      }
    }
  }
  const FlatGrid none({}, 0.3f);
  EXPECT_EQ(none.nearest(0.f, 0.f, 0.3f), -1);
}

// A lattice, so that many neighbours are at exactly the same distance, and as many or more of
// them than asked for: the k returned are at the k smallest distances (which of the tied ones is
// taken does not matter), also where every candidate is at distance 0, and with a radius whose
// square is denormal (the buckets' scale overflows).
TEST(Elevation, TheFlatGridsNearestAreTheNearestAmongTies) {
  std::vector<Eigen::Vector3f> pts;
  for (int i = -20; i <= 20; ++i)
    for (int j = -20; j <= 20; ++j) pts.emplace_back(0.1f * i, 0.1f * j, -1.7f);
  for (int i = 0; i < 40; ++i) pts.emplace_back(0.5f, 0.5f, -1.7f + 0.01f * i);  // 41 at one spot
  const FlatGrid grid(pts, 0.3f);
  // The squared distance as the grid computes it (the same float operations).
  const auto d2 = [](const Eigen::Vector2f& q, const Eigen::Vector3f& p) {
    const float dx = q.x() - p.x(), dy = q.y() - p.y();
    float s = dx * dx;
    s += dy * dy;
    return s;
  };
  int checked = 0;
  for (const Eigen::Vector2f& q : {Eigen::Vector2f(0, 0), Eigen::Vector2f(0.05f, 0), Eigen::Vector2f(0.5f, 0.5f),
                                  Eigen::Vector2f(-1.95f, 1.95f), Eigen::Vector2f(0.53f, -0.21f)}) {
    for (const float radius : {0.f, 1e-20f, 0.15f, 0.35f, 0.6f}) {
      for (const int k : {1, 4, 5, 9, 16}) {
        std::vector<float> all;
        for (const auto& p : pts)
          if (d2(q, p) <= radius * radius) all.push_back(d2(q, p));
        std::sort(all.begin(), all.end());
        all.resize(std::min(all.size(), static_cast<size_t>(k)));
        std::vector<Eigen::Vector3f> got;
        ASSERT_EQ(grid.nearest(q.x(), q.y(), k, radius, &got), static_cast<int>(all.size()))
            << "at (" << q.x() << ", " << q.y() << "), radius " << radius << ", k " << k;
        std::vector<float> d;
        for (const auto& p : got) d.push_back(d2(q, p));
        std::sort(d.begin(), d.end());
        EXPECT_EQ(d, all) << "at (" << q.x() << ", " << q.y() << "), radius " << radius << ", k " << k;
        checked += all.size() == static_cast<size_t>(k);
      }
    }
  }
  EXPECT_GT(checked, 40);
}

TEST(Elevation, PairsOfUrbanSweepsTwelveMetresApartMeasureTheCommonOffset) {
  auto sp = sim::ScenarioParams::preset("urban");
  sim::Simulator s(sp);
  for (const double offset_deg : {0.2, 0.0, -0.15}) {
    sim::LidarParams lp = sim::LidarParams::noiseFree();
    lp.model = "hdl64";
    lp.max_range_m = 120;
    lp.range_sigma_m = 0.02;
    lp.elevation_offset_deg = offset_deg;
    sim::LidarSim lidar(lp, 7);
    double sum = 0;
    const int n = 6;
    for (int k = 0; k < n; ++k) {
      const double ta = s.trajectory().startTime() + 15 + 9 * k, tb = timeAtDistance(s, ta, 12);
      const ElevationParams p;
      const auto a = groundPoints(deskewedScan(lidar, s, ta), 64, p),
                 b = groundPoints(deskewedScan(lidar, s, tb), 64, p);
      const Eigen::Isometry3d T_a_b = (s.trajectory().pose(ta) * lidar.trueExtrinsic()).inverse() *
                                      (s.trajectory().pose(tb) * lidar.trueExtrinsic());
      Eigen::Isometry3d guess = T_a_b;
      guess.translation() += Eigen::Vector3d(0.05, -0.03, 0.04);
      guess.linear() = guess.linear() * Eigen::AngleAxisd(0.1 * kDeg, Eigen::Vector3d::UnitY()).toRotationMatrix();
      const ElevationCalibrator cal{p};
      const ElevationPair pr = cal.solvePair(a, b, guess, 0);
      std::printf("offset %.3f deg, pair at %.0f s: %.4f deg, sigma %.4f deg, %d correspondences, rms %.3f m\n",
                  offset_deg, ta - s.trajectory().startTime(), pr.delta_rad / kDeg, pr.sigma_rad / kDeg,
                  pr.correspondences, pr.rms_m);
      EXPECT_GT(pr.correspondences, 1000) << offset_deg;
      EXPECT_NEAR(pr.delta_rad / kDeg, offset_deg, 0.08) << offset_deg;
      EXPECT_NEAR(pr.range_bias_m, 0, 0.03) << offset_deg;  // the simulated ranges have none
      sum += pr.delta_rad / kDeg;
      if (k == 0) {
        // With the offset applied to both clouds already, the pair measures the same total (to
        // within what the raised points' other matches change: a bookkeeping error would be the
        // offset itself, or twice it).
        auto ca = a, cb = b;
        raiseElevation(ca, offset_deg * kDeg);
        raiseElevation(cb, offset_deg * kDeg);
        const ElevationPair corrected = cal.solvePair(ca, cb, guess, offset_deg * kDeg);
        EXPECT_NEAR(corrected.delta_rad, pr.delta_rad, 0.005 * kDeg) << offset_deg;
      }
    }
    EXPECT_NEAR(sum / n, offset_deg, 0.015);
  }
}

namespace {

struct RouteRun {
  std::vector<Result> results;
  ElevationEstimate estimate;
  double truth_deg = 0;  ///< the simulator's mean elevation error over the rings
  std::vector<double> ring_truth_deg;
};

/// The core over the first `seconds` of a scenario's route (0: all of it), every ring
/// `offset_deg` (plus a per-ring error of `ring_rms_deg`) too low.
RouteRun runRoute(const std::string& scenario, double offset_deg, double ring_rms_deg, double seconds) {
  auto sp = sim::ScenarioParams::preset(scenario);
  sp.duration_s = seconds;
  sp.lidar.elevation_offset_deg = offset_deg;
  sp.lidar.elevation_error_deg = ring_rms_deg;
  sim::Simulator s(sp);
  Params p;
  p.elevation.enabled = true;
  Odometry odo(p);
  RouteRun run;
  auto take = [&](std::vector<Result> rs) { run.results.insert(run.results.end(), rs.begin(), rs.end()); };
  while (auto e = s.next()) {
    if (auto* scan = std::get_if<LidarScan>(&*e))
      take(odo.addScan(*scan));
    else if (auto* i = std::get_if<ImuSample>(&*e))
      take(odo.addImu(*i));
    else if (auto* w = std::get_if<WheelOdom>(&*e))
      take(odo.addWheel(*w));
  }
  take(odo.flush());
  run.estimate = odo.elevation().estimate();
  run.truth_deg = s.truth().at("elevation_offset_deg");
  std::printf(
      "%s, %.2f deg: estimate %.4f +- %.4f deg from %d of %zu pairs (truth %.4f), applied %.4f at %lld, "
      "range bias %.3f m\n",
      scenario.c_str(), offset_deg, run.estimate.delta_rad / kDeg, run.estimate.sigma_rad / kDeg, run.estimate.pairs,
      odo.elevation().pairs().size(), run.truth_deg, run.estimate.applied_rad / kDeg,
      static_cast<long long>(run.estimate.applied_utime), run.estimate.range_bias_m);
  const auto truth = s.lidar().elevationErrorsDeg();
  run.ring_truth_deg = truth;
  std::printf("pairs' own mean %.4f deg; rings: rms %.4f deg; ring truth / estimate [deg]:",
              run.estimate.pair_mean_rad / kDeg, run.estimate.ring_rms_rad / kDeg);
  for (size_t k = 0; k < run.estimate.ring_rad.size() && k < truth.size(); ++k)
    std::printf(" %zu:%.3f/%.3f", k, truth[k], run.estimate.ring_rad[k] / kDeg);
  std::printf("\n");
  return run;
}

}  // namespace

// The simulated urban (HDL-64E, 5-12 m/s), 40 s, every ring 0.2 deg too low: the estimate converges
// on the simulator's truth, is applied once confident and never before; without an offset it
// stays near zero.
TEST(Elevation, OverAnUrbanRouteTheEstimateFindsTheOffsetAndIsAppliedOnceConfident) {
  const RouteRun off = runRoute("urban", 0.2, 0.0, 40);
  EXPECT_NEAR(off.truth_deg, 0.2, 1e-9);
  EXPECT_NEAR(off.estimate.delta_rad / kDeg, 0.2, 0.02);
  EXPECT_NEAR(off.estimate.applied_rad / kDeg, 0.2, 0.03);
  EXPECT_GE(off.estimate.pairs, ElevationParams{}.min_pairs);
  EXPECT_LE(off.estimate.sigma_rad / kDeg, ElevationParams{}.apply_sigma_deg);
  int applied = 0, pairs_before = 0;
  bool seen = false;
  for (const auto& r : off.results) {
    if (r.elevation_pair && r.elevation_pair->used && !seen) ++pairs_before;
    if (r.elevation_applied) {
      ++applied;
      if (!seen) {
        EXPECT_GE(pairs_before, ElevationParams{}.min_pairs);
      }
      seen = true;
    }
  }
  EXPECT_GE(applied, 1);
  EXPECT_GT(off.estimate.applied_utime, off.results.front().utime);

  const RouteRun none = runRoute("urban", 0.0, 0.0, 40);
  EXPECT_NEAR(none.estimate.delta_rad / kDeg, 0.0, 0.02);
  EXPECT_NEAR(none.estimate.applied_rad / kDeg, 0.0, 0.03);
}

// A VLP-16 on the demo route's rolling ground sees too little ground at too few ranges for one
// pair to tell the offset (their scatter is tenths of a degree): its ground spans too few rings
// for a pair to count, so nothing is applied and the odometry runs as without it.
TEST(Elevation, WhereThePairsDisagreeNothingIsApplied) {
  const RouteRun off = runRoute("demo", 0.2, 0.0, 0);
  EXPECT_EQ(off.estimate.pairs, 0);
  EXPECT_EQ(off.estimate.applied_rad, 0.0);
  EXPECT_EQ(off.estimate.applied_utime, 0);
  for (const auto& r : off.results) EXPECT_FALSE(r.elevation_applied);
}

// Twenty pairs of HDL-64E sweeps of the simulated urban 12 m apart, each ring off by its own
// error (0.1 deg rms about 0.2 deg) or all by 0.2: the rings' offsets, solved from the pairs'
// summed equations, come out ring by ring, and their mean is the rings' mean, where the pairs'
// own fits (each a common offset) see the far rings most.
TEST(Elevation, PerRingOffsetsFromPairsOfUrbanSweepsGiveEveryRingAndTheirMean) {
  auto sp = sim::ScenarioParams::preset("urban");
  sim::Simulator s(sp);
  for (const double ring_rms : {0.1, 0.0}) {
    sim::LidarParams lp = sim::LidarParams::noiseFree();
    lp.model = "hdl64";
    lp.max_range_m = 120;
    lp.range_sigma_m = 0.02;
    lp.elevation_offset_deg = 0.2;
    lp.elevation_error_deg = ring_rms;
    sim::LidarSim lidar(lp, 7);
    const ElevationParams p;
    const ElevationCalibrator cal{p};
    RingSystem sys(64);
    double pair_sum = 0;
    const int n = 20;
    for (int k = 0; k < n; ++k) {
      const double ta = s.trajectory().startTime() + 15 + 3 * k, tb = timeAtDistance(s, ta, 12);
      std::vector<int16_t> ra, rb;
      const auto a = groundPoints(deskewedScan(lidar, s, ta), 64, p, &ra),
                 b = groundPoints(deskewedScan(lidar, s, tb), 64, p, &rb);
      ASSERT_EQ(a.size(), ra.size());
      const Eigen::Isometry3d T_a_b = (s.trajectory().pose(ta) * lidar.trueExtrinsic()).inverse() *
                                      (s.trajectory().pose(tb) * lidar.trueExtrinsic());
      Eigen::Isometry3d fitted;
      const ElevationPair pr = cal.solvePair(a, b, T_a_b, 0, &fitted);
      cal.addRingEquations(a, ra, b, rb, fitted, pr, 0, &sys);
      pair_sum += pr.delta_rad / kDeg;
    }
    EXPECT_EQ(sys.pairs, n);
    const RingSolution sol = solveRings(sys, p);
    ASSERT_TRUE(sol.ok);
    const auto truth = lidar.elevationErrorsDeg();
    double seen = 0, truth_mean = 0, est_mean = 0, ss = 0;
    for (int k = 0; k < 64; ++k) {
      if (!sol.seen[k]) continue;
      ++seen, truth_mean += truth[k], est_mean += sol.ring_rad[k] / kDeg;
      ss += std::pow(sol.ring_rad[k] / kDeg - truth[k], 2);
    }
    truth_mean /= seen, est_mean /= seen;
    std::printf(
        "rings %.2f deg rms: %.0f rings seen; their mean %.4f deg, estimated %.4f (all rings %.4f), "
        "per ring rms error %.4f deg; the pairs' own mean %.4f\n",
        ring_rms, seen, truth_mean, est_mean, sol.mean_rad / kDeg, std::sqrt(ss / seen), pair_sum / n);
    EXPECT_GE(seen, 45);
    EXPECT_NEAR(est_mean, truth_mean, 0.01) << ring_rms;
    EXPECT_NEAR(sol.mean_rad / kDeg, est_mean, 0.01) << ring_rms;  // the unseen rings sit at the mean
    EXPECT_LT(std::sqrt(ss / seen), 0.03) << ring_rms;
  }
}

// The per-ring state survives a checkpoint: restored, the estimate, its sigma and every ring's
// offset are the saved ones; a checkpoint cut short is an error naming what was cut.
TEST(Elevation, PerRingStateIsRestoredFromItsCheckpoint) {
  auto sp = sim::ScenarioParams::preset("urban");
  sim::Simulator s(sp);
  sim::LidarParams lp = sim::LidarParams::noiseFree();
  lp.model = "hdl64";
  lp.range_sigma_m = 0.02;
  lp.elevation_offset_deg = 0.2;
  lp.elevation_error_deg = 0.1;
  sim::LidarSim lidar(lp, 7);
  ElevationParams p;
  p.enabled = p.per_ring = true;
  ElevationCalibrator cal(p);
  double t = s.trajectory().startTime() + 15;
  for (int k = 0; k < 16; ++k, t = timeAtDistance(s, t, 3))
    cal.addKeyframe(k, s.trajectory().pose(t) * lidar.trueExtrinsic(), deskewedScan(lidar, s, t), 64);
  ASSERT_GE(cal.estimate().pairs, 8);
  ByteWriter w;
  cal.save(w);
  ElevationCalibrator back(p);
  ByteReader r(w.bytes(), "odometry.ckpt");
  back.restore(r);
  EXPECT_EQ(r.remaining(), 0u);
  EXPECT_EQ(back.estimate().pairs, cal.estimate().pairs);
  EXPECT_DOUBLE_EQ(back.estimate().delta_rad, cal.estimate().delta_rad);
  EXPECT_DOUBLE_EQ(back.estimate().sigma_rad, cal.estimate().sigma_rad);
  ASSERT_EQ(back.estimate().ring_rad.size(), 64u);
  for (int k = 0; k < 64; ++k)
    if (std::isfinite(cal.estimate().ring_rad[k])) {
      EXPECT_DOUBLE_EQ(back.estimate().ring_rad[k], cal.estimate().ring_rad[k]);
    }
  std::printf("16 keyframes: %d pairs, %.4f +- %.4f deg\n", cal.estimate().pairs, cal.estimate().delta_rad / kDeg,
              cal.estimate().sigma_rad / kDeg);

  const std::string cut = w.bytes().substr(0, w.bytes().size() - 100);
  ByteReader rc(cut, "odometry.ckpt");
  ElevationCalibrator none(p);
  try {
    none.restore(rc);
    ADD_FAILURE() << "a cut checkpoint was restored";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("odometry.ckpt"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("elevation"), std::string::npos) << e.what();
  }
}
