// Two solved sessions joined into one graph (graph/joint.hpp): B, placed roughly and bent by its
// own drift, is pulled onto A where their matches say; A, whose first keyframe is held, barely
// moves; neither is tilted; an outlier match does not drag the map.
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

/// The route's keyframes [first, last) in the frame of their first, bent by a yaw drift of
/// `deg_per_m` (what a session's odometry leaves where it had no loop to close).
std::vector<Eigen::Isometry3d> bentSession(const std::vector<Eigen::Isometry3d>& truth, int first, int last,
                                           double deg_per_m) {
  std::vector<Eigen::Isometry3d> v{Eigen::Isometry3d::Identity()};
  for (int i = first + 1; i < last; ++i) {
    Eigen::Isometry3d step = truth[i - 1].inverse() * truth[i];
    step.linear() = step.linear() * Eigen::AngleAxisd(deg_per_m * M_PI / 180, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    v.push_back(v.back() * step);
  }
  return v;
}

TEST(Joint, TwoSessionsBentApartMeetWhereTheirMatchesSayAndNothingTilts) {
  const auto truth = route(120, 0.3);
  // A: the route bent left; B: a second drive of it bent right as much, in a frame of its own.
  // Each is half a metre off at its far end; joined, they should meet about the truth.
  const auto a_own = bentSession(truth, 0, 120, 0.005), b_own = bentSession(truth, 0, 120, -0.005);
  const Eigen::Isometry3d T_true_a = truth[0];
  const JointSession a = sessionOf(a_own, 0), b = sessionOf(b_own, 200);
  // Matches every 10 keyframes between the two views of one place, measured with 1 cm noise.
  std::mt19937 rng(3);
  std::normal_distribution<double> n(0, 0.01);
  std::vector<JointMatch> matches;
  for (int i = 0; i < 120; i += 10) {
    JointMatch m;
    m.a_id = i;
    m.b_id = 200 + i;
    m.T_a_b.translation() = Eigen::Vector3d(n(rng), n(rng), n(rng));
    m.covariance = Matrix6d::Identity() * 1e-4;
    m.covariance.diagonal().tail<3>().setConstant(1e-6);
    matches.push_back(m);
  }
  JointMatch bad = matches[4];  // an outlier, 4 m off
  bad.a_id = 65;
  bad.T_a_b.translation() = Eigen::Vector3d(4, 0, 0);
  matches.push_back(bad);
  // B starts where its first match puts it.
  const Eigen::Isometry3d T_a_b = Eigen::Isometry3d::Identity();

  const JointResult r = solveJoint(a, b, T_a_b, matches, JointParams{});
  ASSERT_EQ(r.a.size(), a.poses.size());
  ASSERT_EQ(r.b.size(), b.poses.size());
  EXPECT_LT(r.cost_after, r.cost_before);
  // Against the truth (A's frame is the truth's moved by T_true_a): worst before and after.
  auto worst = [&](const std::vector<KeyframePose>& poses, int first) {
    double w = 0;
    for (size_t k = 0; k < poses.size(); ++k)
      w = std::max(w, ((T_true_a * poses[k].T_map_body).translation() - truth[first + k].translation()).norm());
    return w;
  };
  std::vector<KeyframePose> a0 = a.poses, b0 = b.poses;
  for (auto& k : b0) k.T_map_body = T_a_b * k.T_map_body;
  const double a_before = worst(a0, 0), b_before = worst(b0, 0), a_after = worst(r.a, 0), b_after = worst(r.b, 0);
  std::printf("against the truth, worst: A %.3f -> %.3f m, B %.3f -> %.3f m\n", a_before, a_after, b_before, b_after);
  EXPECT_GT(a_before, 0.4);
  EXPECT_GT(b_before, 0.4);
  EXPECT_LT(a_after, 0.1);
  EXPECT_LT(b_after, 0.1);
  // A's first keyframe held exactly: the merged map keeps A's frame.
  EXPECT_LT((r.a.front().T_map_body.translation() - a_own.front().translation()).norm(), 1e-9);
  // The good matches met (centimetres); the outlier's stays metres (it lost).
  for (size_t k = 0; k + 1 < matches.size(); ++k) EXPECT_LT(r.match_after_m[k], 0.05) << k;
  EXPECT_GT(r.match_after_m.back(), 3.0);
  // Nothing tilted: every keyframe as level as the route's (which climbs 1 %, level).
  for (const auto& k : r.a) EXPECT_LT(tiltDeg(k.T_map_body), 0.01);
  for (const auto& k : r.b) EXPECT_LT(tiltDeg(k.T_map_body), 0.01);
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
