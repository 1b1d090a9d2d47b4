#include "gcslam/graph/graph.hpp"

#include <ceres/ceres.h>

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <set>
#include <sstream>
#include <utility>

#include "gcslam/common/se3.hpp"
#include "gcslam/common/timer.hpp"
#include "gcslam/graph/factors.hpp"

namespace gcslam::graph {

namespace {

constexpr double kDeg = M_PI / 180;
constexpr int kDenseBelowKeyframes = 60;   ///< local problems this small: dense Cholesky

std::string fmt(double v, int precision = 3) {
  std::ostringstream ss;
  ss.precision(precision);
  ss << v;
  return ss.str();
}

Eigen::Isometry3d toIsometry(const double* p, const double* q) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::Quaterniond(q[3], q[0], q[1], q[2]).normalized().toRotationMatrix();
  T.translation() = Eigen::Vector3d(p[0], p[1], p[2]);
  return T;
}

void fromIsometry(const Eigen::Isometry3d& T, double* p, double* q) {
  const Eigen::Quaterniond qq(T.linear());
  for (int i = 0; i < 3; ++i) p[i] = T.translation()[i];
  q[0] = qq.x();
  q[1] = qq.y();
  q[2] = qq.z();
  q[3] = qq.w();
}

}  // namespace

Eigen::Matrix<double, 3, 2> tangentBasis(const Eigen::Vector3d& u) {
  // Any vector not parallel to u, made perpendicular (Gram-Schmidt), and u x b1.
  const Eigen::Vector3d a = std::abs(u.z()) < 0.9 ? Eigen::Vector3d::UnitZ() : Eigen::Vector3d::UnitX();
  const Eigen::Vector3d b1 = (a - a.dot(u) * u).normalized();
  Eigen::Matrix<double, 3, 2> B;
  B.col(0) = b1;
  B.col(1) = u.cross(b1);
  return B;
}

// --- data -------------------------------------------------------------------------------

enum class Block : uint8_t { P, Q, Tilt, Enu };
struct BlockRef {
  Block block;
  int keyframe;  ///< for P and Q
};

struct PoseGraph::Factor {
  std::unique_ptr<ceres::CostFunction> cost;
  ceres::LossFunction* loss = nullptr;  ///< shared, owned by the graph
  std::vector<BlockRef> blocks;         ///< in the cost function's parameter order
  std::vector<int> keyframes;
  std::string kind;                     ///< odometry, prior, tilt_prior, gravity, gps, heading, loop
  bool active = true;
  int64_t loop_from = -1, loop_to = -1;
};

/// The parameter values a problem works on: the live estimate, or a global job's snapshot.
struct PoseGraph::Snapshot {
  std::vector<std::array<double, 7>> x;  ///< p, q per keyframe
  double tilt[2] = {0, 0}, enu[4] = {0, 0, 0, 0};
};

/// A global solve: the snapshot of the estimate and the active factors, solved by run() alone.
class PoseGraph::Job : public GlobalSolve {
 public:
  Job(int started_at, ceres::Manifold* quaternion, int iterations, const TiltRule& rule)
      : GlobalSolve(started_at), quaternion_(quaternion), iterations_(iterations), rule_(rule) {}
  void run() override;

  Snapshot s;
  std::vector<const Factor*> factors;
  bool enu_ready = false;
  TiltOffset tilt;  ///< the block's state, carried into the solve and out

 private:
  ceres::Manifold* quaternion_;
  int iterations_;
  TiltRule rule_;
};

namespace {

/// Adds `f` to a problem, its blocks from `ptr(ref)`; quaternion blocks on the manifold.
template <class Ptr>
void addToProblem(ceres::Problem& problem, const std::vector<BlockRef>& blocks,
                  ceres::CostFunction* cost, ceres::LossFunction* loss, ceres::Manifold* quaternion, Ptr ptr) {
  std::vector<double*> params;
  for (const auto& b : blocks) {
    double* x = ptr(b);
    if (!problem.HasParameterBlock(x)) {
      const int size = b.block == Block::P ? 3 : b.block == Block::Q ? 4 : b.block == Block::Tilt ? 2 : 4;
      problem.AddParameterBlock(x, size);
      if (b.block == Block::Q) problem.SetManifold(x, quaternion);
    }
    params.push_back(x);
  }
  problem.AddResidualBlock(cost, loss, params);
}

/// The live estimate's parameter block for each reference.
template <class Keyframes>
auto livePointers(Keyframes& keyframes, double* tilt, double* enu) {
  return [&keyframes, tilt, enu](const BlockRef& b) -> double* {
    switch (b.block) {
      case Block::P: return keyframes[b.keyframe].p;
      case Block::Q: return keyframes[b.keyframe].q;
      case Block::Tilt: return tilt;
      case Block::Enu: return enu;
    }
    return nullptr;
  };
}

ceres::Problem::Options problemOptions() {
  ceres::Problem::Options o;
  o.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  o.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  o.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  return o;
}

}  // namespace

// --- construction and inputs ------------------------------------------------------------

PoseGraph::PoseGraph(const Params& p, Execution global)
    : p_(p),
      quaternion_manifold_(std::make_unique<ceres::EigenQuaternionManifold>()),
      loop_loss_(p.loop_cauchy > 0 ? std::make_unique<ceres::CauchyLoss>(p.loop_cauchy) : nullptr),
      gps_loss_(std::make_unique<ceres::HuberLoss>(p.gps_huber)),
      gps_gate_(p),
      global_(global, p.global_apply_after_keyframes) {}

PoseGraph::~PoseGraph() = default;

std::optional<int> PoseGraph::indexOf(int64_t id) const {
  auto it = index_of_id_.find(id);
  if (it == index_of_id_.end()) return std::nullopt;
  return it->second;
}

double PoseGraph::pathBetween(int a, int b) const { return std::abs(keyframes_[b].path_m - keyframes_[a].path_m); }

PoseGraph::Factor& PoseGraph::newFactor(ceres::CostFunction* cost, ceres::LossFunction* loss,
                                        std::vector<int> keyframes, const char* kind) {
  auto f = std::make_unique<Factor>();
  f->cost.reset(cost);
  f->loss = loss;
  f->kind = kind;
  f->keyframes = keyframes;
  const int index = static_cast<int>(factors_.size());
  for (int k : keyframes) keyframes_[k].factors.push_back(index);
  factors_.push_back(std::move(f));
  return *factors_.back();
}

void PoseGraph::addKeyframe(const Keyframe& in) {
  if (index_of_id_.count(in.id)) return;  // a repeated keyframe changes nothing
  const int k = static_cast<int>(keyframes_.size());
  Vertex kf;
  kf.id = in.id;
  kf.utime = in.utime;
  kf.T_odom_body = in.T_odom_body;
  if (k == 0) {
    fromIsometry(in.T_odom_body, kf.p, kf.q);  // the map starts as the odom frame
  } else {
    const Vertex& prev = keyframes_.back();
    const Eigen::Isometry3d T_rel = prev.T_odom_body.inverse() * in.T_odom_body;
    fromIsometry(toIsometry(prev.p, prev.q) * T_rel, kf.p, kf.q);
    kf.path_m = prev.path_m + T_rel.translation().norm();
  }
  keyframes_.push_back(kf);
  index_of_id_[in.id] = k;
  ++counters_.keyframes;
  if (k == 0) {
    const double tilt_sigma = p_.gravity ? p_.prior_sigma_tilt_rad : p_.prior_sigma_tilt_rad_without_gravity;
    Factor& f = newFactor(PriorCost::Create(in.T_odom_body, p_.prior_sigma_m, p_.prior_sigma_yaw_rad, tilt_sigma),
                          nullptr, {0}, "prior");
    f.blocks = {{Block::P, 0}, {Block::Q, 0}};
    if (p_.gravity && p_.tilt_offset) {
      const Eigen::Vector2d d0(p_.tilt_offset_prior_rad[0], p_.tilt_offset_prior_rad[1]);
      tilt_block_[0] = d0.x();
      tilt_block_[1] = d0.y();
      Factor& t = newFactor(TiltPriorCost::Create(d0, p_.tilt_offset_prior_deg * kDeg), nullptr, {}, "tilt_prior");
      t.blocks = {{Block::Tilt, -1}};
    }
    return;
  }
  // Odometry between the previous keyframe and this one.
  const Vertex& prev = keyframes_[k - 1];
  const Eigen::Isometry3d T_rel = prev.T_odom_body.inverse() * in.T_odom_body;
  const double d = T_rel.translation().norm();
  Eigen::Matrix<double, 6, 1> floor;
  floor.head<3>().setConstant(p_.odometry_sigma_floor_m + p_.odometry_sigma_per_m * d);
  floor.tail<3>().setConstant(p_.odometry_sigma_floor_rad + p_.odometry_sigma_rad_per_m * d);
  Eigen::Matrix<double, 6, 6> cov = in.rel_covariance;
  if (!cov.allFinite()) cov.setZero();
  Factor& f = newFactor(BetweenCost::Create(T_rel, sqrtInformation<6>(cov, floor)), nullptr, {k - 1, k}, "odometry");
  f.blocks = {{Block::P, k - 1}, {Block::Q, k - 1}, {Block::P, k}, {Block::Q, k}};
}

void PoseGraph::addGravity(const GravityMeasurement& g) {
  const auto k = indexOf(g.keyframe_id);
  if (!k) {
    unmatched_gravity_.push_back(g);
    return;
  }
  Factor& f = newFactor(GravityCost::Create(g.up_body, g.sigma_rad), nullptr, {*k}, "gravity");
  f.blocks = {{Block::Q, *k}, {Block::Tilt, -1}};
  ++counters_.gravity;
}

void PoseGraph::addGps(const GpsIn& g, UpdateResult& res) {
  auto reject = [&](const std::string& why) {
    ++res.gps_rejected;
    ++counters_.gps_rejected;
    res.notes.push_back("GPS fix at " + std::to_string(g.utime) + " rejected: " + why);
  };
  if (!indexOf(g.keyframe_id)) return reject("its keyframe " + std::to_string(g.keyframe_id) + " is not in the graph");
  if (g.fix == FixType::None) return reject("no fix");
  if (!g.p_enu.allFinite() || !isFinite(g.T_keyframe_fix)) return reject("non-finite position");
  // A covariance that is not finite and positive never reaches the solver (a zero one would
  // be an infinite weight).
  if (!g.cov_enu.allFinite() || g.cov_enu.diagonal().minCoeff() <= 0)
    return reject("covariance not positive (diagonal " + fmt(g.cov_enu(0, 0)) + ", " + fmt(g.cov_enu(1, 1)) + ", " +
                  fmt(g.cov_enu(2, 2)) + ")");
  if (!enu_ready_) {
    pending_gps_.push_back(g);
    counters_.gps_pending = static_cast<int64_t>(pending_gps_.size());
    if (initialiseEnu(res)) global_wanted_ = true;
    return;
  }
  addGpsFactor(g, res);
}

void PoseGraph::addGpsFactor(const GpsIn& g, UpdateResult& res) {
  const int k = *indexOf(g.keyframe_id);
  const Vertex& kf = keyframes_[k];
  const Eigen::Vector3d lever(p_.gps_lever_arm[0], p_.gps_lever_arm[1], p_.gps_lever_arm[2]);
  const Eigen::Vector3d l = g.T_keyframe_fix * lever;
  const Eigen::Vector3d floor = Eigen::Vector3d::Constant(p_.gps_sigma_floor_m);
  const Eigen::Matrix3d S = sqrtInformation<3>(g.cov_enu, floor);
  // Gate against the current estimate, whose uncertainty grows with the distance since the
  // last accepted fix.
  const Eigen::Isometry3d T = toIsometry(kf.p, kf.q);
  const Eigen::Vector3d a = T * l;
  const double c = std::cos(enu_block_[0]), s = std::sin(enu_block_[0]);
  const Eigen::Vector3d pred(c * a.x() - s * a.y() + enu_block_[1], s * a.x() + c * a.y() + enu_block_[2],
                             a.z() + enu_block_[3]);
  const Eigen::Vector3d d = pred - g.p_enu;
  const double since = gps_gate_.pathSinceAccepted(kf.path_m);
  const GpsGate::Verdict verdict = gps_gate_.position(d, S, since);
  if (verdict.decision == GpsGate::Decision::Reject) {
    ++res.gps_rejected;
    ++counters_.gps_rejected;
    res.notes.push_back("GPS fix at " + std::to_string(g.utime) + " rejected: " + fmt(d.norm()) +
                        " m from the estimate (chi2 " + fmt(verdict.chi2) + ")");
    return;
  }
  if (verdict.decision == GpsGate::Decision::AcceptUngated)
    res.notes.push_back("GPS fix at " + std::to_string(g.utime) + " taken ungated after " +
                        std::to_string(p_.gps_reacquire_after) + " rejected in a row (" + fmt(d.norm()) +
                        " m from the estimate)");
  Factor& f = newFactor(GpsCost::Create(g.p_enu, l, S), gps_loss_.get(), {k}, "gps");
  f.blocks = {{Block::P, k}, {Block::Q, k}, {Block::Enu, -1}};
  ++res.gps_added;
  ++counters_.gps_added;
  gps_gate_.accepted(kf.path_m);
  if (!g.heading_enu_rad || !std::isfinite(*g.heading_enu_rad)) return;
  const double sigma = std::max(g.heading_sigma_rad, p_.heading_sigma_floor_rad);
  const Eigen::Quaterniond q_fix = Eigen::Quaterniond(T.linear() * g.T_keyframe_fix.linear());
  const double yaw_pred = enu_block_[0] + yawOf(q_fix);
  const double dyaw = angleDifference(yaw_pred, *g.heading_enu_rad);
  if (!gps_gate_.heading(dyaw, sigma, since)) {
    res.notes.push_back("GPS heading at " + std::to_string(g.utime) + " rejected: " + fmt(dyaw / kDeg) +
                        " deg from the estimate");
    return;
  }
  Factor& h = newFactor(HeadingCost::Create(*g.heading_enu_rad, Eigen::Quaterniond(g.T_keyframe_fix.linear()), sigma),
                        nullptr, {k}, "heading");
  h.blocks = {{Block::Q, k}, {Block::Enu, -1}};
  ++counters_.headings;
}

bool PoseGraph::initialiseEnu(UpdateResult& res) {
  const Eigen::Vector3d lever(p_.gps_lever_arm[0], p_.gps_lever_arm[1], p_.gps_lever_arm[2]);
  std::vector<Eigen::Vector3d> m, e;
  std::vector<double> w;
  for (const auto& g : pending_gps_) {
    const Vertex& kf = keyframes_[*indexOf(g.keyframe_id)];
    m.push_back(toIsometry(kf.p, kf.q) * (g.T_keyframe_fix * lever));
    e.push_back(g.p_enu);
    w.push_back(1.0 / std::max(g.cov_enu(0, 0) + g.cov_enu(1, 1), 2 * p_.gps_sigma_floor_m * p_.gps_sigma_floor_m));
  }
  const auto alignment = alignMapToEnu(m, e, w, p_.gps_init_spread_m);
  if (!alignment) return false;
  enu_block_[0] = alignment->yaw;
  for (int i = 0; i < 3; ++i) enu_block_[1 + i] = alignment->t[i];
  enu_ready_ = true;
  res.info.push_back("map-to-ENU alignment from " + std::to_string(pending_gps_.size()) + " fixes over " +
                      fmt(alignment->spread_m) + " m: yaw " + fmt(alignment->yaw / kDeg) + " deg");
  const std::vector<GpsIn> pending = std::move(pending_gps_);
  pending_gps_.clear();
  counters_.gps_pending = 0;
  for (const auto& g : pending) addGpsFactor(g, res);
  return true;
}

std::pair<Matrix6d, Matrix6d> PoseGraph::loopInformation(const Matrix6d& covariance, double path_m) const {
  Eigen::Matrix<double, 6, 1> floor;
  floor.head<3>().setConstant(p_.odometry_sigma_floor_m);
  floor.tail<3>().setConstant(p_.odometry_sigma_floor_rad);
  const Matrix6d S = sqrtInformation<6>(covariance, floor);
  Matrix6d cov = (S.transpose() * S).inverse();
  cov.diagonal().head<3>().array() += std::pow(p_.loop_drift_per_m * path_m, 2);
  cov.diagonal().tail<3>().array() += std::pow(p_.loop_drift_rad_per_m * path_m, 2);
  return {S, sqrtInformation<6>(cov, floor)};
}

void PoseGraph::addLoop(const LoopClosure& l, UpdateResult& res) {
  auto reject = [&](const std::string& why) {
    ++res.loops_rejected;
    ++counters_.loops_rejected;
    res.notes.push_back("loop " + std::to_string(l.from_id) + " -> " + std::to_string(l.to_id) + " rejected: " + why);
  };
  const auto a = indexOf(l.from_id), b = indexOf(l.to_id);
  if (!a || !b) return reject("keyframe not in the graph");
  if (*a == *b) return reject("a keyframe with itself");
  if (!isFinite(l.T_from_to) || !l.covariance.allFinite()) return reject("non-finite transform or covariance");
  // Gate against the estimate, allowing the odometry's drift over the path between the ends.
  const double path = pathBetween(*a, *b);
  const auto [S, S_gate] = loopInformation(l.covariance, path);
  BetweenCost gate_cost(l.T_from_to, S_gate);
  double r[6];
  gate_cost(keyframes_[*a].p, keyframes_[*a].q, keyframes_[*b].p, keyframes_[*b].q, r);
  const double chi2 = Eigen::Map<Eigen::Matrix<double, 6, 1>>(r).squaredNorm();
  if (chi2 > p_.loop_gate_chi2)
    return reject("disagrees with the estimate (chi2 " + fmt(chi2) + " over " + fmt(path) + " m of path)");
  Factor& f = newFactor(BetweenCost::Create(l.T_from_to, S), loop_loss_.get(), {*a, *b}, "loop");
  f.blocks = {{Block::P, *a}, {Block::Q, *a}, {Block::P, *b}, {Block::Q, *b}};
  f.loop_from = l.from_id;
  f.loop_to = l.to_id;
  ++res.loops_added;
  ++counters_.loops_added;
  global_wanted_ = true;
}

void PoseGraph::relocalise(const MapMatch& m, UpdateResult& res) {
  // A global solve still out works on the session's frame: its result goes in first.
  if (const auto job = global_.wait()) applyGlobal(static_cast<Job&>(*job), res);
  const Eigen::Isometry3d& T = m.T_map_session;
  for (Vertex& v : keyframes_) fromIsometry(T * toIsometry(v.p, v.q), v.p, v.q);
  if (enu_ready_) {
    // p_enu = Rz(psi) p_session + t, p_session = T^-1 p_map, T's rotation taken as its yaw (both
    // frames are levelled by gravity): psi' = psi - yaw, t' = t - Rz(psi') t_T.
    const double yaw = std::atan2(T.linear()(1, 0), T.linear()(0, 0));
    enu_block_[0] -= yaw;
    const Eigen::Vector2d t = Eigen::Rotation2Dd(enu_block_[0]) * T.translation().head<2>();
    enu_block_[1] -= t.x();
    enu_block_[2] -= t.y();
    enu_block_[3] -= T.translation().z();
  }
  // The map fixes the gauge now: the first keyframe's prior would hold the session where its
  // own frame put it.
  for (auto& f : factors_)
    if (f->kind == "prior") f->active = false;
  in_session_frame_ = false;
  T_map_session_ = T;
  relocalised_at_utime_ = relocalised_applied_utime_ = m.utime;
  res.relocalised = true;
  res.info.push_back("relocalised in the saved map at keyframe " + std::to_string(m.keyframe_id) +
                     ": the session's " + std::to_string(keyframes_.size()) + " keyframes moved into its frame");
  global_wanted_ = true;
}

void PoseGraph::addAnchor(const MapMatch& m, UpdateResult& res) {
  auto reject = [&](const std::string& why) {
    ++res.anchors_rejected;
    ++counters_.anchors_rejected;
    res.notes.push_back("map match of keyframe " + std::to_string(m.keyframe_id) + " onto map keyframe " +
                        std::to_string(m.map_keyframe_id) + " rejected: " + why);
  };
  const auto k = indexOf(m.keyframe_id);
  if (!k) return reject("keyframe not in the graph");
  if (in_session_frame_) return reject("the session is not placed in the map yet");
  // Gate against the estimate, allowing the odometry's drift since the newest anchored keyframe
  // (a session back on the map after a stretch on odometry alone).
  const double path = last_anchored_ < 0 ? 0 : pathBetween(last_anchored_, *k);
  const auto [S, S_gate] = loopInformation(m.covariance, path);
  AnchorCost gate(m.T_map_prior, m.T_prior_body, S_gate);
  double r[6];
  gate(keyframes_[*k].p, keyframes_[*k].q, r);
  const double chi2 = Eigen::Map<Eigen::Matrix<double, 6, 1>>(r).squaredNorm();
  if (!m.relocalising && chi2 > p_.loop_gate_chi2)
    return reject("disagrees with the estimate (chi2 " + fmt(chi2) + " over " + fmt(path) + " m of path)");
  Factor& f = newFactor(AnchorCost::Create(m.T_map_prior, m.T_prior_body, S), loop_loss_.get(), {*k}, "anchor");
  f.blocks = {{Block::P, *k}, {Block::Q, *k}};
  ++res.anchors_added;
  ++counters_.anchors_added;
  // Back on the map after more than a window on odometry: the whole graph follows.
  if (last_anchored_ >= 0 && *k - last_anchored_ > p_.window_keyframes) global_wanted_ = true;
  last_anchored_ = std::max(last_anchored_, *k);
}

// --- solving ----------------------------------------------------------------------------

void PoseGraph::solveLocal(const std::vector<int>& touched, UpdateResult& res) {
  const int n = static_cast<int>(keyframes_.size());
  std::set<int> active(touched.begin(), touched.end());
  for (int k = std::max(0, n - p_.window_keyframes); k < n; ++k) active.insert(k);
  active.insert(moved_.begin(), moved_.end());
  std::set<int> factor_ids, boundary;
  for (int k : active)
    for (int fi : keyframes_[k].factors)
      if (factors_[fi]->active) factor_ids.insert(fi);
  for (int fi : factor_ids)
    for (int k : factors_[fi]->keyframes)
      if (!active.count(k)) boundary.insert(k);
  ceres::Problem problem(problemOptions());
  const auto ptr = livePointers(keyframes_, tilt_block_, enu_block_);
  for (int fi : factor_ids) {
    const Factor& f = *factors_[fi];
    addToProblem(problem, f.blocks, f.cost.get(), f.loss, quaternion_manifold_.get(), ptr);
  }
  for (int k : boundary) {
    problem.SetParameterBlockConstant(keyframes_[k].p);
    problem.SetParameterBlockConstant(keyframes_[k].q);
  }
  // The shared blocks are the global tier's to estimate.
  if (problem.HasParameterBlock(tilt_block_)) problem.SetParameterBlockConstant(tilt_block_);
  if (problem.HasParameterBlock(enu_block_)) problem.SetParameterBlockConstant(enu_block_);
  std::vector<Eigen::Isometry3d> before;
  for (int k : active) before.push_back(toIsometry(keyframes_[k].p, keyframes_[k].q));
  const LinearSolver linear =
      static_cast<int>(active.size()) < kDenseBelowKeyframes ? LinearSolver::Dense : LinearSolver::Sparse;
  const SolveOutcome o = solve(problem, p_.local_iterations, linear, Tolerance::Default);
  res.active = static_cast<int>(active.size());
  res.boundary = static_cast<int>(boundary.size());
  res.residuals = problem.NumResidualBlocks();
  res.iterations = o.iterations;
  res.cost = o.cost;
  // Keyframes that moved stay active next time (iSAM2's fluid relinearisation, in spirit).
  moved_.clear();
  size_t i = 0;
  for (int k : active) {
    const Eigen::Isometry3d after = toIsometry(keyframes_[k].p, keyframes_[k].q);
    const Eigen::Isometry3d d = before[i++].inverse() * after;
    if (d.translation().norm() > p_.moved_threshold_m || rotationAngle(d.linear()) > p_.moved_threshold_rad)
      moved_.push_back(k);
  }
  res.moved = static_cast<int64_t>(moved_.size());
}

void PoseGraph::solveAll(UpdateResult& res, int iterations, Tolerance tolerance) {
  ceres::Problem problem(problemOptions());
  const auto ptr = livePointers(keyframes_, tilt_block_, enu_block_);
  for (const auto& f : factors_)
    if (f->active) addToProblem(problem, f->blocks, f->cost.get(), f->loss, quaternion_manifold_.get(), ptr);
  if (problem.NumResidualBlocks() == 0) return;
  const bool was_observed = tilt_.observed;
  const SolveOutcome o = solveWithTilt(problem, tilt_block_, TiltRule::fromParams(p_), tilt_, iterations, tolerance);
  if (tilt_.observed && !was_observed) res.info.push_back(tiltObservedNote(tilt_));
  res.active = static_cast<int>(keyframes_.size());
  res.boundary = 0;
  res.residuals = problem.NumResidualBlocks();
  res.iterations = o.iterations;
  res.cost = o.cost;
  ++counters_.global_solves;
}

void PoseGraph::Job::run() {
  ceres::Problem problem(problemOptions());
  auto ptr = [this](const BlockRef& b) -> double* {
    switch (b.block) {
      case Block::P: return s.x[b.keyframe].data();
      case Block::Q: return s.x[b.keyframe].data() + 3;
      case Block::Tilt: return s.tilt;
      case Block::Enu: return s.enu;
    }
    return nullptr;
  };
  for (const Factor* f : factors) addToProblem(problem, f->blocks, f->cost.get(), f->loss, quaternion_, ptr);
  solveWithTilt(problem, s.tilt, rule_, tilt, iterations_, Tolerance::Default);
}

void PoseGraph::startGlobal(UpdateResult& res) {
  auto job = std::make_unique<Job>(static_cast<int>(keyframes_.size()), quaternion_manifold_.get(),
                                   p_.global_iterations, TiltRule::fromParams(p_));
  job->s.x.resize(keyframes_.size());
  for (size_t k = 0; k < keyframes_.size(); ++k) {
    std::copy(keyframes_[k].p, keyframes_[k].p + 3, job->s.x[k].begin());
    std::copy(keyframes_[k].q, keyframes_[k].q + 4, job->s.x[k].begin() + 3);
  }
  std::copy(tilt_block_, tilt_block_ + 2, job->s.tilt);
  job->tilt = tilt_;
  std::copy(enu_block_, enu_block_ + 4, job->s.enu);
  job->enu_ready = enu_ready_;
  for (const auto& f : factors_)
    if (f->active) job->factors.push_back(f.get());
  global_.start(std::move(job));
  global_out_ = true;
  since_global_ = 0;
  global_wanted_ = false;
  res.global_started = true;
}

void PoseGraph::applyGlobal(Job& job, UpdateResult& res) {
  global_out_ = false;
  const int n = static_cast<int>(job.s.x.size());
  if (n == 0) return;
  // Keyframes added since the snapshot move with the correction of its newest keyframe.
  const Eigen::Isometry3d solved_last = toIsometry(job.s.x[n - 1].data(), job.s.x[n - 1].data() + 3);
  const Eigen::Isometry3d current_last = toIsometry(keyframes_[n - 1].p, keyframes_[n - 1].q);
  const Eigen::Isometry3d correction = solved_last * current_last.inverse();
  for (int k = 0; k < n; ++k) {
    std::copy(job.s.x[k].begin(), job.s.x[k].begin() + 3, keyframes_[k].p);
    std::copy(job.s.x[k].begin() + 3, job.s.x[k].end(), keyframes_[k].q);
  }
  for (size_t k = n; k < keyframes_.size(); ++k)
    fromIsometry(correction * toIsometry(keyframes_[k].p, keyframes_[k].q), keyframes_[k].p, keyframes_[k].q);
  std::copy(job.s.tilt, job.s.tilt + 2, tilt_block_);
  if (job.enu_ready) std::copy(job.s.enu, job.s.enu + 4, enu_block_);
  if (job.tilt.observed && !tilt_.observed) res.info.push_back(tiltObservedNote(job.tilt));
  tilt_ = job.tilt;
  ++counters_.global_solves;
  res.global_applied = true;
  // Around the seam the newest keyframes are refined by the next local updates.
  moved_.clear();
  for (int k = std::max(0, n - p_.window_keyframes); k < static_cast<int>(keyframes_.size()); ++k) moved_.push_back(k);
  // Only loops the solve saw are judged: one added since sits on keyframes it has not solved.
  retractLoops(res, &job.factors);
}

void PoseGraph::retractLoops(UpdateResult& res, const std::vector<const Factor*>* solved) {
  // A loop that, after the whole graph has been solved, still disagrees with it beyond the
  // gate is taken out (Cauchy's loss kept it from bending the map meanwhile).
  for (auto& f : factors_) {
    if (!f->active || f->kind != "loop") continue;
    if (solved && std::find(solved->begin(), solved->end(), f.get()) == solved->end()) continue;
    const Vertex& a = keyframes_[f->keyframes[0]];
    const Vertex& b = keyframes_[f->keyframes[1]];
    const double* params[4] = {a.p, a.q, b.p, b.q};
    double r[6];
    f->cost->Evaluate(params, r, nullptr);
    const double chi2 = Eigen::Map<Eigen::Matrix<double, 6, 1>>(r).squaredNorm();
    if (chi2 <= p_.loop_retract_chi2) continue;
    f->active = false;
    ++res.loops_retracted;
    ++counters_.loops_retracted;
    global_wanted_ = true;
    res.notes.push_back("loop " + std::to_string(f->loop_from) + " -> " + std::to_string(f->loop_to) +
                        " retracted: chi2 " + fmt(chi2) + " after the global solve");
  }
}

// --- the update -------------------------------------------------------------------------

UpdateResult PoseGraph::update(const NewFactors& factors, const NewValues& values, const UpdateOptions& options) {
  UpdateResult res;
  ScopedTimer timer(&res.ms);
  // A global solve whose result is due first (its solver says when: global_solve.hpp).
  if (const auto job = global_.due(static_cast<int>(keyframes_.size() + values.keyframes.size())))
    applyGlobal(static_cast<Job&>(*job), res);
  for (const auto& m : factors.map_matches)
    if (m.relocalising && in_session_frame_) {
      relocalise(m, res);
      // Corrected poses from this update's keyframe on are in the map's frame.
      if (!values.keyframes.empty()) relocalised_applied_utime_ = values.keyframes.front().utime;
    }
  const size_t before = keyframes_.size();
  for (const auto& k : values.keyframes) addKeyframe(k);
  std::vector<int> touched;
  for (size_t k = before; k < keyframes_.size(); ++k) touched.push_back(static_cast<int>(k));
  if (p_.gravity) {
    std::vector<GravityMeasurement> waiting;
    waiting.swap(unmatched_gravity_);
    for (const auto& g : waiting) addGravity(g);
    for (const auto& g : factors.gravity) addGravity(g);
    counters_.gravity_unmatched = static_cast<int64_t>(unmatched_gravity_.size());
  }
  if (p_.gps)
    for (const auto& g : factors.gps) {
      addGps(g, res);
      if (auto k = indexOf(g.keyframe_id)) touched.push_back(*k);
    }
  if (p_.loops)
    for (const auto& l : factors.loops) {
      addLoop(l, res);
      for (int64_t id : {l.from_id, l.to_id})
        if (auto k = indexOf(id)) touched.push_back(*k);
    }
  for (const auto& m : factors.map_matches) {
    addAnchor(m, res);
    if (auto k = indexOf(m.keyframe_id)) touched.push_back(*k);
  }
  res.keyframes = static_cast<int>(keyframes_.size());
  if (keyframes_.empty()) return res;
  if (p_.mode == "batch") {
    solveAll(res, p_.global_iterations, Tolerance::Default);
    retractLoops(res);
    return res;
  }
  solveLocal(touched, res);
  since_global_ += static_cast<int>(keyframes_.size() - before);
  if (!global_out_ && (options.force_global || global_wanted_ || since_global_ >= p_.global_every_keyframes))
    startGlobal(res);
  return res;
}

UpdateResult PoseGraph::finish() {
  UpdateResult res;
  ScopedTimer timer(&res.ms);
  if (const auto job = global_.wait()) applyGlobal(static_cast<Job&>(*job), res);
  res.keyframes = static_cast<int>(keyframes_.size());
  if (keyframes_.empty()) return res;
  solveAll(res, p_.global_iterations, Tolerance::Optimum);
  retractLoops(res);
  if (global_wanted_) {  // a loop left: once more without it
    solveAll(res, p_.global_iterations, Tolerance::Optimum);
    global_wanted_ = false;
  }
  return res;
}

UpdateResult PoseGraph::solveFromOdometry(int iterations) {
  UpdateResult res;
  ScopedTimer timer(&res.ms);
  global_.wait();  // a solve still out is dropped: everything is solved again from here
  global_out_ = false;
  for (size_t k = 1; k < keyframes_.size(); ++k) {
    const Vertex& prev = keyframes_[k - 1];
    const Eigen::Isometry3d T_rel = prev.T_odom_body.inverse() * keyframes_[k].T_odom_body;
    fromIsometry(toIsometry(prev.p, prev.q) * T_rel, keyframes_[k].p, keyframes_[k].q);
  }
  tilt_block_[0] = p_.tilt_offset_prior_rad[0];
  tilt_block_[1] = p_.tilt_offset_prior_rad[1];
  tilt_ = TiltOffset{};
  res.keyframes = static_cast<int>(keyframes_.size());
  solveAll(res, iterations, Tolerance::Optimum);
  return res;
}

// --- outputs ----------------------------------------------------------------------------

std::vector<StampedPose> PoseGraph::trajectory() const {
  std::vector<StampedPose> out;
  for (const auto& [id, k] : index_of_id_) out.push_back({keyframes_[k].utime, toIsometry(keyframes_[k].p, keyframes_[k].q)});
  return out;
}

std::vector<int64_t> PoseGraph::ids() const {
  std::vector<int64_t> out;
  for (const auto& [id, k] : index_of_id_) out.push_back(id);
  return out;
}

std::vector<KeyframePose> PoseGraph::keyframePoses() const {
  std::vector<KeyframePose> out;
  out.reserve(keyframes_.size());
  for (const auto& [id, k] : index_of_id_)
    out.push_back({id, keyframes_[k].utime, toIsometry(keyframes_[k].p, keyframes_[k].q)});
  return out;
}

std::optional<Eigen::Isometry3d> PoseGraph::pose(int64_t id) const {
  const auto k = indexOf(id);
  if (!k) return std::nullopt;
  return toIsometry(keyframes_[*k].p, keyframes_[*k].q);
}

Eigen::Isometry3d PoseGraph::mapFromOdom() const {
  if (keyframes_.empty()) return Eigen::Isometry3d::Identity();
  const Vertex& k = keyframes_.back();
  return toIsometry(k.p, k.q) * k.T_odom_body.inverse();
}

std::optional<std::pair<double, Eigen::Vector3d>> PoseGraph::enuAlignment() const {
  if (!enu_ready_) return std::nullopt;
  return std::make_pair(enu_block_[0], Eigen::Vector3d(enu_block_[1], enu_block_[2], enu_block_[3]));
}

double PoseGraph::cost() const {
  double sum = 0;
  for (const auto& f : factors_) {
    if (!f->active) continue;
    std::vector<const double*> params;
    for (const auto& b : f->blocks) {
      switch (b.block) {
        case Block::P: params.push_back(keyframes_[b.keyframe].p); break;
        case Block::Q: params.push_back(keyframes_[b.keyframe].q); break;
        case Block::Tilt: params.push_back(tilt_block_); break;
        case Block::Enu: params.push_back(enu_block_); break;
      }
    }
    std::vector<double> r(f->cost->num_residuals());
    f->cost->Evaluate(params.data(), r.data(), nullptr);
    for (double x : r) sum += x * x;
  }
  return 0.5 * sum;
}

}  // namespace gcslam::graph
