#include "gcslam/graph/joint.hpp"

#include <ceres/ceres.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <tuple>

#include "gcslam/graph/factors.hpp"

namespace gcslam::graph {

namespace {

using State = std::array<double, 7>;  ///< p (3), q (x y z w)

State stateOf(const Eigen::Isometry3d& T) {
  const Eigen::Quaterniond q(T.linear());
  return {T.translation().x(), T.translation().y(), T.translation().z(), q.x(), q.y(), q.z(), q.w()};
}

Eigen::Isometry3d poseOf(const State& s) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::Quaterniond(s[6], s[3], s[4], s[5]).normalized().toRotationMatrix();
  T.translation() = Eigen::Vector3d(s[0], s[1], s[2]);
  return T;
}

bool finite(const Eigen::Isometry3d& T) { return T.matrix().allFinite(); }

/// One session's keyframes as Ceres states, by id, and its path length at each.
struct Vertices {
  std::map<int64_t, State> x;
  std::map<int64_t, double> path_m;
};

Vertices verticesOf(const JointSession& s, const Eigen::Isometry3d& T, const char* name) {
  if (s.poses.empty()) throw std::invalid_argument(std::string("joint solve: session ") + name + " has no keyframe");
  Vertices v;
  double path = 0;
  for (size_t i = 0; i < s.poses.size(); ++i) {
    const KeyframePose& k = s.poses[i];
    if (!finite(k.T_map_body))
      throw std::invalid_argument(std::string("joint solve: session ") + name + " keyframe " + std::to_string(k.id) +
                                  " has a non-finite pose");
    if (i > 0) path += (k.T_map_body.translation() - s.poses[i - 1].T_map_body.translation()).norm();
    if (!v.x.emplace(k.id, stateOf(T * k.T_map_body)).second)
      throw std::invalid_argument(std::string("joint solve: session ") + name + " has keyframe " + std::to_string(k.id) +
                                  " twice");
    v.path_m[k.id] = path;
  }
  return v;
}

double translationResidual(const State& a, const State& b, const Eigen::Isometry3d& T_a_b) {
  return ((poseOf(a) * T_a_b).translation() - poseOf(b).translation()).norm();
}

/// The yaw and translation that best move `from` onto `to` (least squares, closed form): both
/// sessions are levelled, so a rigid correction between them is a turn about the vertical.
Eigen::Isometry3d fitYawTranslation(const std::vector<Eigen::Vector3d>& from, const std::vector<Eigen::Vector3d>& to) {
  Eigen::Vector3d cf = Eigen::Vector3d::Zero(), ct = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < from.size(); ++i) cf += from[i], ct += to[i];
  cf /= double(from.size());
  ct /= double(to.size());
  double s = 0, c = 0;
  for (size_t i = 0; i < from.size(); ++i) {
    const Eigen::Vector3d f = from[i] - cf, t = to[i] - ct;
    c += f.x() * t.x() + f.y() * t.y();
    s += f.x() * t.y() - f.y() * t.x();
  }
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(std::atan2(s, c), Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.translation() = ct - T.linear() * cf;
  return T;
}

/// B's placement refined by all the matches at once: the placement came from the first two
/// that agreed, and a tenth of a degree of its yaw (or tilt) is decimetres a few hundred metres
/// on, which the joint solve would otherwise take out by bending both sessions. Both sessions
/// are levelled, so the placement's tilt is dropped (its yaw kept), then yaw and translation are
/// fitted; the matches more than three times the median (and 0.2 m) off are left out, and
/// fitted again.
Eigen::Isometry3d refinePlacement(const JointSession& a, const JointSession& b, const Eigen::Isometry3d& T_placed,
                                  const std::vector<JointMatch>& matches) {
  Eigen::Isometry3d T_a_b = T_placed;
  T_a_b.linear() =
      Eigen::AngleAxisd(std::atan2(T_placed.linear()(1, 0), T_placed.linear()(0, 0)), Eigen::Vector3d::UnitZ()).toRotationMatrix();
  std::map<int64_t, Eigen::Isometry3d> pa, pb;
  for (const auto& k : a.poses) pa[k.id] = k.T_map_body;
  for (const auto& k : b.poses) pb[k.id] = T_a_b * k.T_map_body;
  std::vector<Eigen::Vector3d> from, to;
  for (const JointMatch& m : matches) {
    const auto ia = pa.find(m.a_id), ib = pb.find(m.b_id);
    if (ia == pa.end() || ib == pb.end()) continue;  // named in the error of solveJoint
    from.push_back(ib->second.translation());
    to.push_back((ia->second * m.T_a_b).translation());
  }
  if (from.size() < 3) return T_a_b;
  Eigen::Isometry3d fit = fitYawTranslation(from, to);
  std::vector<double> r;
  for (size_t i = 0; i < from.size(); ++i) r.push_back((fit * from[i] - to[i]).norm());
  std::vector<double> sorted = r;
  std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
  const double keep = std::max(3 * sorted[sorted.size() / 2], 0.2);
  std::vector<Eigen::Vector3d> f2, t2;
  for (size_t i = 0; i < from.size(); ++i)
    if (r[i] <= keep) f2.push_back(from[i]), t2.push_back(to[i]);
  if (f2.size() >= 3) fit = fitYawTranslation(f2, t2);
  return fit * T_a_b;
}

/// A session's shape: between factors from its own final relative poses (consecutive keyframes
/// and the ends of its loops, the odometry's sigmas over the path between), and a level factor
/// on every keyframe (its final up direction).
void addShape(ceres::Problem& problem, const JointSession& s, Vertices& v, const char* name, const JointParams& p,
              ceres::Manifold* quaternion, double* level_tilt) {
  auto between = [&](int64_t i, int64_t j) {
    const auto xi = v.x.find(i), xj = v.x.find(j);
    if (xi == v.x.end() || xj == v.x.end())
      throw std::invalid_argument(std::string("joint solve: session ") + name + " loop " + std::to_string(i) + " -> " +
                                  std::to_string(j) + " names a keyframe it does not have");
    const double d = std::abs(v.path_m.at(j) - v.path_m.at(i));
    Eigen::Matrix<double, 6, 1> sigma;
    sigma.head<3>().setConstant(p.shape_sigma_floor_m + p.shape_sigma_per_m * d);
    sigma.tail<3>().setConstant(p.shape_sigma_floor_rad + p.shape_sigma_rad_per_m * d);
    const Matrix6d S = sigma.cwiseInverse().asDiagonal();
    const Eigen::Isometry3d T_ij = poseOf(xi->second).inverse() * poseOf(xj->second);
    problem.AddResidualBlock(BetweenCost::Create(T_ij, S), nullptr, xi->second.data(), xi->second.data() + 3,
                             xj->second.data(), xj->second.data() + 3);
  };
  for (size_t i = 1; i < s.poses.size(); ++i) between(s.poses[i - 1].id, s.poses[i].id);
  for (const auto& [i, j] : s.loops) between(i, j);
  for (auto& [id, x] : v.x) {
    const Eigen::Vector3d up_body = poseOf(x).linear().transpose() * Eigen::Vector3d::UnitZ();
    problem.AddResidualBlock(GravityCost::Create(up_body, p.level_sigma_rad), nullptr, x.data() + 3, level_tilt);
    problem.SetManifold(x.data() + 3, quaternion);
  }
}

/// Every keyframe of a session tied to its solved pose in the session's frame block.
void addSessionFactors(ceres::Problem& problem, const JointSession& s, Vertices& v, State& frame, const JointParams& p,
                       ceres::Manifold* quaternion) {
  Eigen::Matrix<double, 6, 1> sigma;
  sigma << Eigen::Vector3d::Constant(p.session_sigma_m), Eigen::Vector3d::Constant(p.session_sigma_rad);
  const Matrix6d S = sigma.cwiseInverse().asDiagonal();
  for (const KeyframePose& k : s.poses) {
    State& x = v.x.at(k.id);
    problem.AddResidualBlock(BetweenCost::Create(k.T_map_body, S), nullptr, frame.data(), frame.data() + 3, x.data(),
                             x.data() + 3);
  }
  problem.SetManifold(frame.data() + 3, quaternion);
}

}  // namespace

JointParams JointParams::from(const Params& p) {
  JointParams j;
  j.shape_sigma_floor_m = p.odometry_sigma_floor_m;
  j.shape_sigma_per_m = p.odometry_sigma_per_m;
  j.shape_sigma_floor_rad = p.odometry_sigma_floor_rad;
  j.shape_sigma_rad_per_m = p.odometry_sigma_rad_per_m;
  j.match_sigma_floor_m = p.odometry_sigma_floor_m;
  j.match_sigma_floor_rad = p.odometry_sigma_floor_rad;
  j.session_sigma_m = p.merge_session_sigma_m;
  j.session_sigma_rad = p.merge_session_sigma_rad;
  j.match_cauchy = p.loop_cauchy;
  return j;
}

JointResult solveJoint(const JointSession& a, const JointSession& b, const Eigen::Isometry3d& T_a_b,
                       const std::vector<JointMatch>& matches, const JointParams& p) {
  if (!finite(T_a_b)) throw std::invalid_argument("joint solve: non-finite T_a_b");
  const Eigen::Isometry3d T_start = refinePlacement(a, b, T_a_b, matches);
  Vertices va = verticesOf(a, Eigen::Isometry3d::Identity(), "A"), vb = verticesOf(b, T_start, "B");
  const std::map<int64_t, State> a0 = va.x, b0 = vb.x;

  // The manifold and the loss outlive the problem, which does not own them.
  const auto quaternion = std::make_unique<ceres::EigenQuaternionManifold>();
  std::unique_ptr<ceres::LossFunction> loss;
  if (p.match_cauchy > 0) loss = std::make_unique<ceres::CauchyLoss>(p.match_cauchy);
  ceres::Problem::Options po;
  po.manifold_ownership = po.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(po);
  double level_tilt[2] = {0, 0};  // the gravity factor's tilt-offset block, held at zero

  // Each session's frame: A's held at the identity, B's free from the refined placement.
  State frame_a = stateOf(Eigen::Isometry3d::Identity()), frame_b = stateOf(T_start);
  for (auto [session, v, frame, name] : {std::tuple{&a, &va, &frame_a, "A"}, std::tuple{&b, &vb, &frame_b, "B"}}) {
    addShape(problem, *session, *v, name, p, quaternion.get(), level_tilt);
    addSessionFactors(problem, *session, *v, *frame, p, quaternion.get());
  }
  problem.SetParameterBlockConstant(frame_a.data());
  problem.SetParameterBlockConstant(frame_a.data() + 3);
  problem.SetParameterBlockConstant(level_tilt);
  problem.SetParameterBlockConstant(va.x.begin()->second.data());
  problem.SetParameterBlockConstant(va.x.begin()->second.data() + 3);

  JointResult out;
  Eigen::Matrix<double, 6, 1> floor;
  floor << Eigen::Vector3d::Constant(p.match_sigma_floor_m), Eigen::Vector3d::Constant(p.match_sigma_floor_rad);
  for (const JointMatch& m : matches) {
    const auto xa = va.x.find(m.a_id);
    const auto xb = vb.x.find(m.b_id);
    if (xa == va.x.end() || xb == vb.x.end())
      throw std::invalid_argument("joint solve: match A " + std::to_string(m.a_id) + " - B " + std::to_string(m.b_id) +
                                  " names a keyframe the sessions do not have");
    if (!finite(m.T_a_b) || !m.covariance.allFinite())
      throw std::invalid_argument("joint solve: match A " + std::to_string(m.a_id) + " - B " + std::to_string(m.b_id) +
                                  " is not finite");
    problem.AddResidualBlock(BetweenCost::Create(m.T_a_b, sqrtInformation<6>(m.covariance, floor)), loss.get(),
                             xa->second.data(), xa->second.data() + 3, xb->second.data(), xb->second.data() + 3);
    out.match_before_m.push_back(translationResidual(xa->second, xb->second, m.T_a_b));
  }

  ceres::Solver::Options so;
  so.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
  so.max_num_iterations = p.iterations;
  so.logging_type = ceres::SILENT;
  so.num_threads = 1;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  out.cost_before = summary.initial_cost;
  out.cost_after = summary.final_cost;
  out.iterations = static_cast<int>(summary.iterations.size());
  out.converged = summary.termination_type == ceres::CONVERGENCE;
  out.T_a_b_refined = T_start;
  out.T_a_b_solved = poseOf(frame_b);

  for (const JointMatch& m : matches)
    out.match_after_m.push_back(translationResidual(va.x.at(m.a_id), vb.x.at(m.b_id), m.T_a_b));
  auto collect = [](const JointSession& s, const Vertices& v, const std::map<int64_t, State>& start,
                    std::vector<KeyframePose>& poses, double& moved) {
    for (const KeyframePose& k : s.poses) {
      const State& x = v.x.at(k.id);
      poses.push_back({k.id, k.utime, poseOf(x)});
      moved = std::max(moved, (poseOf(x).translation() - poseOf(start.at(k.id)).translation()).norm());
    }
  };
  collect(a, va, a0, out.a, out.moved_a_max_m);
  collect(b, vb, b0, out.b, out.moved_b_max_m);
  return out;
}

}  // namespace gcslam::graph
