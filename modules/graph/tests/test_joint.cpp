// Two solved sessions joined into one graph (graph/joint.hpp): B, in a frame of its own and
// placed roughly, is put where its matches say; A, whose frame is held, barely moves; neither is
// tilted or bent; an outlier match does not drag the map.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "gcslam/common/so3.hpp"
#include "gcslam/graph/joint.hpp"

using namespace gcslam;
using namespace gcslam::graph;

namespace {

/// A level route of `n` keyframes 1 m apart, turning slowly, on a gentle slope.
std::vector<Eigen::Isometry3d> route(int n, double yaw0) {
  std::vector<Eigen::Isometry3d> v;
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  double yaw = yaw0;
  for (int i = 0; i < n; ++i) {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    T.translation() = p;
    v.push_back(T);
    yaw += 0.01;
    p += Eigen::Vector3d(std::cos(yaw), std::sin(yaw), 0.01);
  }
  return v;
}

JointSession sessionOf(const std::vector<Eigen::Isometry3d>& poses, int64_t first_id) {
  JointSession s;
  for (size_t i = 0; i < poses.size(); ++i)
    s.poses.push_back({first_id + int64_t(i), int64_t(i) * 100000, poses[i]});
  return s;
}

double tiltDeg(const Eigen::Isometry3d& T) {
  return std::acos(std::clamp((T.linear() * Eigen::Vector3d::UnitZ()).z(), -1.0, 1.0)) * 180 / M_PI;
}

}  // namespace

/// The route's keyframes [first, last) seen by a session in a frame of its own (`T_frame` in the
/// truth's), each position off by `noise_m` (what the session's own solve leaves).
std::vector<Eigen::Isometry3d> sessionView(const std::vector<Eigen::Isometry3d>& truth, int first, int last,
                                           const Eigen::Isometry3d& T_frame, double noise_m, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0, noise_m);
  std::vector<Eigen::Isometry3d> v;
  for (int i = first; i < last; ++i) {
    Eigen::Isometry3d T = T_frame.inverse() * truth[i];
    T.translation() += Eigen::Vector3d(n(rng), n(rng), n(rng));
    v.push_back(T);
  }
  return v;
}

TEST(Joint, ASecondSessionInAFrameOfItsOwnIsPlacedByItsMatchesAndNothingTilts) {
  const auto truth = route(160, 0.3);
  // A: keyframes 0..119 in the truth's frame; B: 40..159 in a frame of its own, a day later.
  // Each is good to 1 cm (its own solve).
  Eigen::Isometry3d T_true_b = Eigen::Isometry3d::Identity();
  T_true_b.linear() = Eigen::AngleAxisd(1.1, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T_true_b.translation() = Eigen::Vector3d(30, -12, 2);
  const auto a_own = sessionView(truth, 0, 120, Eigen::Isometry3d::Identity(), 0.01, 1);
  const auto b_own = sessionView(truth, 40, 160, T_true_b, 0.01, 2);
  const JointSession a = sessionOf(a_own, 0), b = sessionOf(b_own, 200);
  // Matches every 5 keyframes where both were, measured with 2 cm noise.
  std::mt19937 rng(3);
  std::normal_distribution<double> n(0, 0.02);
  std::vector<JointMatch> matches;
  for (int i = 40; i < 120; i += 5) {
    JointMatch m;
    m.a_id = i;
    m.b_id = 200 + (i - 40);
    m.T_a_b = truth[i].inverse() * truth[i];  // the same place: identity, plus the noise
    m.T_a_b.translation() = Eigen::Vector3d(n(rng), n(rng), n(rng));
    m.covariance = Matrix6d::Identity() * 4e-4;
    m.covariance.diagonal().tail<3>().setConstant(1e-6);
    matches.push_back(m);
  }
  JointMatch bad = matches[4];  // an outlier, 4 m off
  bad.a_id = 65;
  bad.T_a_b.translation() = Eigen::Vector3d(4, 0, 0);
  matches.push_back(bad);
  // B placed as its first two matches would place it: 1 deg of yaw, 0.2 deg of tilt and half a
  // metre off.
  Eigen::Isometry3d T_a_b = T_true_b;
  T_a_b.translation() += Eigen::Vector3d(0.5, 0, 0.3);
  T_a_b.linear() = T_a_b.linear() * Eigen::AngleAxisd(M_PI / 180, Eigen::Vector3d::UnitZ()).toRotationMatrix() *
                   Eigen::AngleAxisd(0.2 * M_PI / 180, Eigen::Vector3d::UnitX()).toRotationMatrix();

  const JointResult r = solveJoint(a, b, T_a_b, matches, JointParams{});
  ASSERT_EQ(r.a.size(), a.poses.size());
  ASSERT_EQ(r.b.size(), b.poses.size());
  EXPECT_LT(r.cost_after, r.cost_before);
  double a_worst = 0, b_before = 0, b_after = 0;
  for (size_t k = 0; k < a.poses.size(); ++k)
    a_worst = std::max(a_worst, (r.a[k].T_map_body.translation() - truth[k].translation()).norm());
  for (size_t k = 0; k < b.poses.size(); ++k) {
    b_before = std::max(b_before, ((T_a_b * b_own[k]).translation() - truth[40 + k].translation()).norm());
    b_after = std::max(b_after, (r.b[k].T_map_body.translation() - truth[40 + k].translation()).norm());
  }
  std::printf("against the truth, worst: A %.3f m after; B %.3f m placed, %.3f m after\n", a_worst, b_before, b_after);
  EXPECT_GT(b_before, 1.0);
  EXPECT_LT(a_worst, 0.05);  // its own 1 cm noise, 3 sigma over 120 keyframes, and what B moved in it
  EXPECT_LT(b_after, 0.06);
  // B's frame found: the truth's within centimetres and hundredths of a degree.
  const Eigen::Isometry3d d = T_true_b.inverse() * r.T_a_b_solved;
  EXPECT_LT(d.translation().norm(), 0.03);
  EXPECT_LT(Eigen::AngleAxisd(d.linear()).angle() * 180 / M_PI, 0.05);
  // A's first keyframe held exactly: the merged map keeps A's frame.
  EXPECT_LT((r.a.front().T_map_body.translation() - a_own.front().translation()).norm(), 1e-9);
  // The good matches met within their noise; the outlier's stays metres (it lost).
  for (size_t k = 0; k + 1 < matches.size(); ++k) EXPECT_LT(r.match_after_m[k], 0.08) << k;
  EXPECT_GT(r.match_after_m.back(), 3.0);
  // Nothing tilted: every keyframe as level as the route's (which climbs 1 %, level).
  for (const auto& k : r.a) EXPECT_LT(tiltDeg(k.T_map_body), 0.01);
  for (const auto& k : r.b) EXPECT_LT(tiltDeg(k.T_map_body), 0.01);
}

TEST(Joint, AFarSessionPlacedByTwoMatchesAHairOffIsTurnedIntoPlaceNotBent) {
  // 400 m of route, mapped twice without error; B placed 0.5 deg and 0.3 m off (what two
  // matches at its start give): 3.5 m off at its far end. The matches along the whole route
  // show it; the fix is a turn of B, not a bend of both.
  const auto truth = route(400, 0.2);
  const JointSession a = sessionOf(truth, 0), b = sessionOf(truth, 1000);
  std::vector<JointMatch> matches;
  std::mt19937 rng(5);
  std::normal_distribution<double> n(0, 0.01);
  for (int i = 0; i < 400; i += 5) {
    JointMatch m;
    m.a_id = i;
    m.b_id = 1000 + i;
    m.T_a_b.translation() = Eigen::Vector3d(n(rng), n(rng), n(rng));
    m.covariance = Matrix6d::Identity() * 1e-4;
    m.covariance.diagonal().tail<3>().setConstant(1e-6);
    matches.push_back(m);
  }
  Eigen::Isometry3d T_a_b = Eigen::Isometry3d::Identity();
  T_a_b.linear() = Eigen::AngleAxisd(0.5 * M_PI / 180, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T_a_b.translation() = Eigen::Vector3d(0.3, -0.2, 0);
  const JointResult r = solveJoint(a, b, T_a_b, matches, JointParams{});
  double a_worst = 0, b_worst = 0;
  for (size_t k = 0; k < truth.size(); ++k) {
    a_worst = std::max(a_worst, (r.a[k].T_map_body.translation() - truth[k].translation()).norm());
    b_worst = std::max(b_worst, (r.b[k].T_map_body.translation() - truth[k].translation()).norm());
  }
  std::printf("worst against the truth after the solve: A %.3f m, B %.3f m\n", a_worst, b_worst);
  EXPECT_LT(a_worst, 0.02);
  EXPECT_LT(b_worst, 0.03);
  // The refined placement is the truth's (identity) within the matches' noise.
  EXPECT_LT(r.T_a_b_refined.translation().norm(), 0.02);
  EXPECT_LT(Eigen::AngleAxisd(r.T_a_b_refined.linear()).angle(), 0.01 * M_PI / 180);
}

TEST(Joint, RefusesWhatItCannotSolve) {
  const auto truth = route(10, 0);
  const JointSession a = sessionOf(truth, 0), b = sessionOf(truth, 100);
  JointMatch m;
  m.a_id = 3;
  m.b_id = 7;  // B's ids start at 100
  EXPECT_THROW(solveJoint(a, b, Eigen::Isometry3d::Identity(), {m}, JointParams{}), std::invalid_argument);
  EXPECT_THROW(solveJoint(JointSession{}, b, Eigen::Isometry3d::Identity(), {}, JointParams{}), std::invalid_argument);
  JointSession looped = a;
  looped.loops.push_back({0, 42});
  EXPECT_THROW(solveJoint(looped, b, Eigen::Isometry3d::Identity(), {}, JointParams{}), std::invalid_argument);
}
