#include "gcslam/graph/graph.hpp"

#include <ceres/ceres.h>

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <set>
#include <sstream>

#include "gcslam/common/se3.hpp"
#include "gcslam/common/timer.hpp"
#include "gcslam/graph/factors.hpp"

namespace gcslam::graph {

namespace {

constexpr double kDeg = M_PI / 180;
constexpr int kDenseBelowKeyframes = 60;   ///< local problems this small: dense Cholesky
constexpr double kHeadingGateChi2 = 10.83;  ///< 99.9 % of chi-square, 1 DoF
constexpr double kHeadingDriftRadPerM = 1e-3;  ///< [rad/m] yaw growth since the last fix
constexpr double kHeadingGateFloorRad = 0.02;   ///< [rad] the estimate's own yaw uncertainty
constexpr int kEnuMinFixes = 5;

std::string fmt(double v, int precision = 3) {
  std::ostringstream ss;
  ss.precision(precision);
  ss << v;
  return ss.str();
}

/// Upper-triangular S with S^T S = cov^-1, the covariance's diagonal floored at floor^2.
template <int N>
Eigen::Matrix<double, N, N> sqrtInformation(Eigen::Matrix<double, N, N> cov, const Eigen::Matrix<double, N, 1>& floor) {
  cov = 0.5 * (cov + cov.transpose());
  for (int i = 0; i < N; ++i) cov(i, i) = std::max(cov(i, i), floor[i] * floor[i]);
  const Eigen::Matrix<double, N, N> info = cov.inverse();
  return Eigen::LLT<Eigen::Matrix<double, N, N>>(0.5 * (info + info.transpose())).matrixU();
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
      .get("loop_retract_chi2", p.loop_retract_chi2);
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
      {"loop_gate_chi2", p.loop_gate_chi2}, {"loop_retract_chi2", p.loop_retract_chi2}};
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

struct PoseGraph::GlobalJob {
  Snapshot s;
  std::vector<const Factor*> factors;
  bool tilt_variable = false, enu_variable = false, enu_ready = false;
  int started_at = 0;  ///< keyframes in the graph when it started
  std::future<void> done;
  // Results.
  int iterations = 0, residuals = 0;
  double cost = 0;
  TiltOffset tilt;
};

namespace {

/// Adds `f` to a problem, its blocks from `ptr(ref)`; quaternion blocks on the manifold.
template <class Ptr>
void addToProblem(ceres::Problem& problem, const PoseGraph* /*graph*/, const std::vector<BlockRef>& blocks,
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

/// Ceres' default tolerances stop a pose graph within about a millimetre of its optimum; the
/// last solve of a run (and the batch reference) goes to the optimum itself.
constexpr double kFinalFunctionTolerance = 1e-12, kFinalGradientTolerance = 1e-14;

ceres::Solver::Summary solve(ceres::Problem& problem, int iterations, bool dense, bool to_the_optimum = false) {
  ceres::Solver::Options so;
  if (to_the_optimum) {
    so.function_tolerance = kFinalFunctionTolerance;
    so.gradient_tolerance = kFinalGradientTolerance;
  }
  so.linear_solver_type = dense ? ceres::DENSE_NORMAL_CHOLESKY : ceres::SPARSE_NORMAL_CHOLESKY;
  so.max_num_iterations = iterations;
  so.num_threads = 1;
  so.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  return summary;
}

/// The tilt block's 2x2 covariance in a solved problem (empty if Ceres cannot compute it).
std::optional<Eigen::Matrix2d> tiltCovariance(ceres::Problem& problem, double* tilt) {
  ceres::Covariance::Options co;
  co.num_threads = 1;
  ceres::Covariance cov(co);
  const std::vector<std::pair<const double*, const double*>> blocks = {{tilt, tilt}};
  if (!cov.Compute(blocks, &problem)) return std::nullopt;
  Eigen::Matrix<double, 2, 2, Eigen::RowMajor> C;
  if (!cov.GetCovarianceBlock(tilt, tilt, C.data())) return std::nullopt;
  return Eigen::Matrix2d(C);
}

/// The data's own 1-sigma [rad] of the tilt block in its worst direction: the posterior's
/// information less the prior's; infinite when the data add next to nothing.
double dataSigma(const Eigen::Matrix2d& C, double prior_sigma) {
  const Eigen::Matrix2d info = C.inverse() - Eigen::Matrix2d::Identity() / (prior_sigma * prior_sigma);
  const double weakest = Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(info).eigenvalues().minCoeff();
  return weakest > 0 ? 1 / std::sqrt(weakest) : std::numeric_limits<double>::infinity();
}

/// When the tilt block is estimated: its prior's sigma and how well the data must fix it.
struct TiltRule {
  bool estimate = false;
  double prior_sigma_rad = 0, observed_sigma_rad = 0;
};

/// The block's covariance at the solved point (made variable for it if it was held), the
/// data's share of it, and whether that observes the block (latched once it does).
/// `x` to 9 significant digits. Ceres orders a covariance's rows by the parameter blocks'
/// addresses (a std::map of pointers), so its last digits depend on where the allocator put
/// the blocks, which differs between two identical runs (docs/DECISIONS.md 73); a sigma has no
/// meaning there, and rounded, `gcslam run` stays bit for bit.
double significant9(double x) {
  if (!std::isfinite(x) || x == 0) return x;
  const double scale = std::pow(10.0, 8 - std::floor(std::log10(std::abs(x))));
  return std::round(x * scale) / scale;
}

void judgeTilt(ceres::Problem& problem, double* block, const TiltRule& rule, TiltOffset& tilt) {
  problem.SetParameterBlockVariable(block);
  const auto C = tiltCovariance(problem, block);
  if (!C) return;
  tilt.sigma = C->diagonal().cwiseSqrt().unaryExpr([](double v) { return significant9(v); });
  tilt.sigma_known = true;
  tilt.data_sigma = significant9(dataSigma(*C, rule.prior_sigma_rad));
  tilt.observed = tilt.observed || tilt.data_sigma <= rule.observed_sigma_rad;
}

TiltRule tiltRule(const Params& p) {
  return {p.gravity && p.tilt_offset, p.tilt_offset_prior_deg * kDeg, p.tilt_offset_observed_sigma_rad};
}

struct SolveOutcome {
  int iterations = 0;
  double cost = 0;
};

/// Solves `problem` with the tilt block held at its value until the data observe it; the solve
/// that first observes it is repeated with the block free. `tilt` carries the block's state.
SolveOutcome solveWithTilt(ceres::Problem& problem, double* block, const TiltRule& rule, TiltOffset& tilt,
                           int iterations, bool to_the_optimum) {
  const bool in_problem = problem.HasParameterBlock(block);
  if (in_problem && !(rule.estimate && tilt.observed)) problem.SetParameterBlockConstant(block);
  auto summary = solve(problem, iterations, false, to_the_optimum);
  SolveOutcome out{static_cast<int>(summary.iterations.size()), summary.final_cost};
  if (in_problem && rule.estimate) {
    const bool was_observed = tilt.observed;
    judgeTilt(problem, block, rule, tilt);
    if (!was_observed && tilt.observed) {
      summary = solve(problem, iterations, false, to_the_optimum);
      out.iterations += static_cast<int>(summary.iterations.size());
      out.cost = summary.final_cost;
      judgeTilt(problem, block, rule, tilt);
    }
  }
  tilt.d = Eigen::Vector2d(block[0], block[1]);
  return out;
}

/// The note of the update in which the tilt block is first observed.
std::string tiltObservedNote(const TiltOffset& t) {
  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(3);
  s << "tilt offset observed (the data fix it to " << 1e3 * t.data_sigma << " mrad): estimated from now on, ("
    << 1e3 * t.d.x() << ", " << 1e3 * t.d.y() << ") mrad";
  return s.str();
}

}  // namespace

// --- construction and inputs ------------------------------------------------------------

PoseGraph::PoseGraph(const Params& p)
    : p_(p),
      quaternion_manifold_(std::make_unique<ceres::EigenQuaternionManifold>()),
      loop_loss_(p.loop_cauchy > 0 ? std::make_unique<ceres::CauchyLoss>(p.loop_cauchy) : nullptr),
      gps_loss_(std::make_unique<ceres::HuberLoss>(p.gps_huber)) {}

PoseGraph::~PoseGraph() {
  if (job_ && job_->done.valid()) job_->done.wait();
}

std::optional<int> PoseGraph::indexOf(int64_t id) const {
  auto it = index_of_id_.find(id);
  if (it == index_of_id_.end()) return std::nullopt;
  return it->second;
}

double PoseGraph::pathBetween(int a, int b) const { return std::abs(keyframes_[b].path_m - keyframes_[a].path_m); }

PoseGraph::Factor& PoseGraph::newFactor(ceres::CostFunction* cost, ceres::LossFunction* loss, std::vector<int> kfs,
                                        const char* kind) {
  auto f = std::make_unique<Factor>();
  f->cost.reset(cost);
  f->loss = loss;
  f->kind = kind;
  f->keyframes = kfs;
  const int index = static_cast<int>(factors_.size());
  for (int k : kfs) keyframes_[k].factors.push_back(index);
  factors_.push_back(std::move(f));
  return *factors_.back();
}

void PoseGraph::addKeyframe(const KeyframeIn& in) {
  if (index_of_id_.count(in.id)) return;  // a repeated keyframe changes nothing
  const int k = static_cast<int>(keyframes_.size());
  Keyframe kf;
  kf.id = in.id;
  kf.utime = in.utime;
  kf.T_odom_body = in.T_odom_body;
  if (k == 0) {
    fromIsometry(in.T_odom_body, kf.p, kf.q);  // the map starts as the odom frame
  } else {
    const Keyframe& prev = keyframes_.back();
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
  const Keyframe& prev = keyframes_[k - 1];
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

void PoseGraph::addGravity(const GravityIn& g) {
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
  addGpsFactor(g, res, true);
}

void PoseGraph::addGpsFactor(const GpsIn& g, UpdateResult& res, bool gate) {
  const int k = *indexOf(g.keyframe_id);
  const Keyframe& kf = keyframes_[k];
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
  const double since = last_gps_keyframe_ < 0 ? 0.0 : pathBetween(last_gps_keyframe_, k);
  Eigen::Matrix3d cov_gate = S.transpose() * S;
  cov_gate = cov_gate.inverse();
  cov_gate.diagonal().array() += std::pow(p_.gps_gate_floor_m + p_.gps_drift_per_m * since, 2);
  const double chi2 = d.dot(cov_gate.inverse() * d);
  if (gate && chi2 > p_.gps_gate_chi2) {
    if (++gps_gated_in_a_row_ <= p_.gps_reacquire_after) {
      ++res.gps_rejected;
      ++counters_.gps_rejected;
      res.notes.push_back("GPS fix at " + std::to_string(g.utime) + " rejected: " + fmt(d.norm()) +
                          " m from the estimate (chi2 " + fmt(chi2) + ")");
      return;
    }
    res.notes.push_back("GPS fix at " + std::to_string(g.utime) + " taken ungated after " +
                        std::to_string(p_.gps_reacquire_after) + " rejected in a row (" + fmt(d.norm()) +
                        " m from the estimate)");
  }
  gps_gated_in_a_row_ = 0;
  Factor& f = newFactor(GpsCost::Create(g.p_enu, l, S), gps_loss_.get(), {k}, "gps");
  f.blocks = {{Block::P, k}, {Block::Q, k}, {Block::Enu, -1}};
  ++res.gps_added;
  ++counters_.gps_added;
  last_gps_keyframe_ = k;
  if (!g.heading_enu_rad || !std::isfinite(*g.heading_enu_rad)) return;
  const double sigma = std::max(g.heading_sigma_rad, p_.heading_sigma_floor_rad);
  const Eigen::Quaterniond q_fix = Eigen::Quaterniond(T.linear() * g.T_keyframe_fix.linear());
  const double yaw_pred = enu_block_[0] + yawOf(q_fix);
  const double dyaw = angleDifference(yaw_pred, *g.heading_enu_rad);
  const double gate_sigma = std::hypot(sigma, kHeadingGateFloorRad + kHeadingDriftRadPerM * since);
  if (gate && dyaw * dyaw > kHeadingGateChi2 * gate_sigma * gate_sigma) {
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
  // The map's yaw is arbitrary: fit psi and t by a weighted 2D alignment of the antenna's map
  // positions to the fixes once the route has spread (before, psi is unobservable).
  if (static_cast<int>(pending_gps_.size()) < kEnuMinFixes) return false;
  const Eigen::Vector3d lever(p_.gps_lever_arm[0], p_.gps_lever_arm[1], p_.gps_lever_arm[2]);
  std::vector<Eigen::Vector3d> m, e;
  std::vector<double> w;
  for (const auto& g : pending_gps_) {
    const Keyframe& kf = keyframes_[*indexOf(g.keyframe_id)];
    m.push_back(toIsometry(kf.p, kf.q) * (g.T_keyframe_fix * lever));
    e.push_back(g.p_enu);
    w.push_back(1.0 / std::max(g.cov_enu(0, 0) + g.cov_enu(1, 1), 2 * p_.gps_sigma_floor_m * p_.gps_sigma_floor_m));
  }
  double spread = 0;
  for (const auto& x : m) spread = std::max(spread, (x - m.front()).head<2>().norm());
  if (spread < p_.gps_init_spread_m) return false;
  YawTranslation f = fitYawTranslation(m, e, w);
  double psi = f.yaw;
  Eigen::Vector3d t = f.t;
  // Once more without the fixes far from the first fit (multipath, a jump).
  std::vector<double> w2 = w;
  for (size_t i = 0; i < m.size(); ++i) {
    const double c = std::cos(psi), s = std::sin(psi);
    const Eigen::Vector3d pred(c * m[i].x() - s * m[i].y() + t.x(), s * m[i].x() + c * m[i].y() + t.y(), m[i].z() + t.z());
    const double sigma = std::sqrt(1.0 / w[i]);
    if ((pred - e[i]).norm() > 3 * sigma + 1.0) w2[i] = 0;
  }
  if (std::count_if(w2.begin(), w2.end(), [](double x) { return x > 0; }) < kEnuMinFixes) return false;
  f = fitYawTranslation(m, e, w2);
  psi = f.yaw;
  t = f.t;
  enu_block_[0] = psi;
  for (int i = 0; i < 3; ++i) enu_block_[1 + i] = t[i];
  enu_ready_ = true;
  res.info.push_back("map-to-ENU alignment from " + std::to_string(pending_gps_.size()) + " fixes over " +
                      fmt(spread) + " m: yaw " + fmt(psi / kDeg) + " deg");
  const std::vector<GpsIn> pending = std::move(pending_gps_);
  pending_gps_.clear();
  counters_.gps_pending = 0;
  for (const auto& g : pending) addGpsFactor(g, res, true);
  return true;
}

void PoseGraph::addLoop(const LoopIn& l, UpdateResult& res) {
  auto reject = [&](const std::string& why) {
    ++res.loops_rejected;
    ++counters_.loops_rejected;
    res.notes.push_back("loop " + std::to_string(l.from_id) + " -> " + std::to_string(l.to_id) + " rejected: " + why);
  };
  const auto a = indexOf(l.from_id), b = indexOf(l.to_id);
  if (!a || !b) return reject("keyframe not in the graph");
  if (*a == *b) return reject("a keyframe with itself");
  if (!isFinite(l.T_from_to) || !l.covariance.allFinite()) return reject("non-finite transform or covariance");
  Eigen::Matrix<double, 6, 1> floor;
  floor.head<3>().setConstant(p_.odometry_sigma_floor_m);
  floor.tail<3>().setConstant(p_.odometry_sigma_floor_rad);
  const Eigen::Matrix<double, 6, 6> S = sqrtInformation<6>(l.covariance, floor);
  // Gate against the estimate, allowing the odometry's drift over the path between the ends.
  const double path = pathBetween(*a, *b);
  Eigen::Matrix<double, 6, 6> cov = (S.transpose() * S).inverse();
  cov.diagonal().head<3>().array() += std::pow(p_.loop_drift_per_m * path, 2);
  cov.diagonal().tail<3>().array() += std::pow(p_.loop_drift_rad_per_m * path, 2);
  const Eigen::Matrix<double, 6, 6> S_gate = sqrtInformation<6>(cov, floor);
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
    addToProblem(problem, this, f.blocks, f.cost.get(), f.loss, quaternion_manifold_.get(), ptr);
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
  const auto summary = solve(problem, p_.local_iterations, static_cast<int>(active.size()) < kDenseBelowKeyframes);
  res.active = static_cast<int>(active.size());
  res.boundary = static_cast<int>(boundary.size());
  res.residuals = problem.NumResidualBlocks();
  res.iterations = static_cast<int>(summary.iterations.size());
  res.cost = summary.final_cost;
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

void PoseGraph::solveAll(UpdateResult& res, int iterations, bool to_the_optimum) {
  ceres::Problem problem(problemOptions());
  const auto ptr = livePointers(keyframes_, tilt_block_, enu_block_);
  for (const auto& f : factors_)
    if (f->active) addToProblem(problem, this, f->blocks, f->cost.get(), f->loss, quaternion_manifold_.get(), ptr);
  if (problem.NumResidualBlocks() == 0) return;
  const bool was_observed = tilt_.observed;
  const SolveOutcome o = solveWithTilt(problem, tilt_block_, tiltRule(p_), tilt_, iterations, to_the_optimum);
  if (tilt_.observed && !was_observed) res.info.push_back(tiltObservedNote(tilt_));
  res.active = static_cast<int>(keyframes_.size());
  res.boundary = 0;
  res.residuals = problem.NumResidualBlocks();
  res.iterations = o.iterations;
  res.cost = o.cost;
  ++counters_.global_solves;
}

void PoseGraph::startGlobal(UpdateResult& res) {
  auto job = std::make_unique<GlobalJob>();
  job->started_at = static_cast<int>(keyframes_.size());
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
  GlobalJob* j = job.get();
  ceres::Manifold* quaternion = quaternion_manifold_.get();
  const int iterations = p_.global_iterations;
  const TiltRule rule = tiltRule(p_);
  j->done = std::async(std::launch::async, [j, quaternion, iterations, rule] {
    ceres::Problem problem(problemOptions());
    auto ptr = [j](const BlockRef& b) -> double* {
      switch (b.block) {
        case Block::P: return j->s.x[b.keyframe].data();
        case Block::Q: return j->s.x[b.keyframe].data() + 3;
        case Block::Tilt: return j->s.tilt;
        case Block::Enu: return j->s.enu;
      }
      return nullptr;
    };
    for (const Factor* f : j->factors) addToProblem(problem, nullptr, f->blocks, f->cost.get(), f->loss, quaternion, ptr);
    const SolveOutcome o = solveWithTilt(problem, j->s.tilt, rule, j->tilt, iterations, false);
    j->iterations = o.iterations;
    j->residuals = problem.NumResidualBlocks();
    j->cost = o.cost;
  });
  job_ = std::move(job);
  since_global_ = 0;
  global_wanted_ = false;
  res.global_started = true;
}

void PoseGraph::applyGlobal(GlobalJob& job, UpdateResult& res) {
  job.done.get();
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
    const Keyframe& a = keyframes_[f->keyframes[0]];
    const Keyframe& b = keyframes_[f->keyframes[1]];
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
  // A finished global solve first (deterministic: exactly when due).
  if (job_) {
    const bool due = p_.deterministic
                         ? static_cast<int>(keyframes_.size()) + static_cast<int>(values.keyframes.size()) >=
                               job_->started_at + p_.global_apply_after_keyframes
                         : job_->done.wait_for(std::chrono::seconds(0)) == std::future_status::ready;
    if (due) {
      applyGlobal(*job_, res);
      job_.reset();
    }
  }
  const size_t before = keyframes_.size();
  for (const auto& k : values.keyframes) addKeyframe(k);
  std::vector<int> touched;
  for (size_t k = before; k < keyframes_.size(); ++k) touched.push_back(static_cast<int>(k));
  if (p_.gravity) {
    std::vector<GravityIn> waiting;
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
  res.keyframes = static_cast<int>(keyframes_.size());
  if (keyframes_.empty()) return res;
  if (p_.mode == "batch") {
    solveAll(res, p_.global_iterations);
    retractLoops(res);
    return res;
  }
  solveLocal(touched, res);
  since_global_ += static_cast<int>(keyframes_.size() - before);
  if (!job_ && (options.force_global || global_wanted_ || since_global_ >= p_.global_every_keyframes))
    startGlobal(res);
  return res;
}

UpdateResult PoseGraph::finish() {
  UpdateResult res;
  ScopedTimer timer(&res.ms);
  if (job_) {
    applyGlobal(*job_, res);
    job_.reset();
  }
  res.keyframes = static_cast<int>(keyframes_.size());
  if (keyframes_.empty()) return res;
  solveAll(res, p_.global_iterations, true);
  retractLoops(res);
  if (global_wanted_) {  // a loop left: once more without it
    solveAll(res, p_.global_iterations, true);
    global_wanted_ = false;
  }
  return res;
}

UpdateResult PoseGraph::solveFromOdometry(int iterations) {
  UpdateResult res;
  ScopedTimer timer(&res.ms);
  if (job_) {
    job_->done.wait();
    job_.reset();
  }
  for (size_t k = 1; k < keyframes_.size(); ++k) {
    const Keyframe& prev = keyframes_[k - 1];
    const Eigen::Isometry3d T_rel = prev.T_odom_body.inverse() * keyframes_[k].T_odom_body;
    fromIsometry(toIsometry(prev.p, prev.q) * T_rel, keyframes_[k].p, keyframes_[k].q);
  }
  tilt_block_[0] = p_.tilt_offset_prior_rad[0];
  tilt_block_[1] = p_.tilt_offset_prior_rad[1];
  tilt_ = TiltOffset{};
  res.keyframes = static_cast<int>(keyframes_.size());
  solveAll(res, iterations, true);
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

std::optional<Eigen::Isometry3d> PoseGraph::pose(int64_t id) const {
  const auto k = indexOf(id);
  if (!k) return std::nullopt;
  return toIsometry(keyframes_[*k].p, keyframes_[*k].q);
}

Eigen::Isometry3d PoseGraph::mapFromOdom() const {
  if (keyframes_.empty()) return Eigen::Isometry3d::Identity();
  const Keyframe& k = keyframes_.back();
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
