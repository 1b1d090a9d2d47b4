#include "gcslam/graph/g2o.hpp"

#include <ceres/ceres.h>

#include <algorithm>
#include <array>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "gcslam/graph/factors.hpp"

namespace gcslam::graph {

namespace {
Eigen::Isometry3d pose(const double* v) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = Eigen::Vector3d(v[0], v[1], v[2]);
  T.linear() = Eigen::Quaterniond(v[6], v[3], v[4], v[5]).normalized().toRotationMatrix();
  return T;
}
}  // namespace

G2oGraph readG2o(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot open pose graph " + path.string());
  G2oGraph g;
  std::string line;
  int lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    std::istringstream ss(line);
    std::string tag;
    if (!(ss >> tag) || tag[0] == '#') continue;
    auto fail = [&](const std::string& what) {
      throw std::runtime_error(path.string() + ":" + std::to_string(lineno) + ": " + what);
    };
    if (tag == "VERTEX_SE3:QUAT") {
      G2oVertex v;
      double x[7];
      if (!(ss >> v.id)) fail("vertex without an id");
      for (double& d : x)
        if (!(ss >> d)) fail("vertex " + std::to_string(v.id) + ": expected x y z qx qy qz qw");
      v.T = pose(x);
      g.vertices.push_back(v);
    } else if (tag == "EDGE_SE3:QUAT") {
      G2oEdge e;
      double x[7];
      if (!(ss >> e.from >> e.to)) fail("edge without its two ids");
      for (double& d : x)
        if (!(ss >> d)) fail("edge " + std::to_string(e.from) + "-" + std::to_string(e.to) + ": expected x y z qx qy qz qw");
      e.T_from_to = pose(x);
      for (int r = 0; r < 6; ++r)
        for (int c = r; c < 6; ++c) {
          if (!(ss >> e.information(r, c))) fail("edge information: expected the 21 numbers of its upper triangle");
          e.information(c, r) = e.information(r, c);
        }
      if (!e.information.allFinite()) fail("non-finite information");
      g.edges.push_back(e);
    } else {
      fail("unknown record '" + tag + "' (this reader takes VERTEX_SE3:QUAT and EDGE_SE3:QUAT)");
    }
  }
  std::sort(g.vertices.begin(), g.vertices.end(), [](const G2oVertex& a, const G2oVertex& b) { return a.id < b.id; });
  if (g.vertices.empty()) throw std::runtime_error(path.string() + ": no vertices");
  return g;
}

double g2oChi2(const G2oGraph& g, const PoseMap& poses) {
  double sum = 0;
  for (const auto& e : g.edges) {
    const Eigen::Matrix<double, 6, 6> S = Eigen::LLT<Eigen::Matrix<double, 6, 6>>(e.information).matrixU();
    BetweenCost cost(e.T_from_to, S);
    const Eigen::Isometry3d& A = poses.at(e.from);
    const Eigen::Isometry3d& B = poses.at(e.to);
    const Eigen::Quaterniond qa(A.linear()), qb(B.linear());
    const double pa[3] = {A.translation().x(), A.translation().y(), A.translation().z()};
    const double pb[3] = {B.translation().x(), B.translation().y(), B.translation().z()};
    const double qa4[4] = {qa.x(), qa.y(), qa.z(), qa.w()}, qb4[4] = {qb.x(), qb.y(), qb.z(), qb.w()};
    double r[6];
    cost(pa, qa4, pb, qb4, r);
    sum += Eigen::Map<Eigen::Matrix<double, 6, 1>>(r).squaredNorm();
  }
  return sum;
}

PoseMap solveG2oAtOnce(const G2oGraph& g) {
  std::map<int64_t, std::array<double, 7>> x;
  for (const auto& v : g.vertices) {
    const Eigen::Quaterniond q(v.T.linear());
    x[v.id] = {v.T.translation().x(), v.T.translation().y(), v.T.translation().z(), q.x(), q.y(), q.z(), q.w()};
  }
  ceres::Problem problem;
  ceres::Manifold* qm = new ceres::EigenQuaternionManifold();
  for (const auto& e : g.edges) {
    const Eigen::Matrix<double, 6, 6> S = Eigen::LLT<Eigen::Matrix<double, 6, 6>>(e.information).matrixU();
    auto& a = x.at(e.from);
    auto& b = x.at(e.to);
    problem.AddResidualBlock(BetweenCost::Create(e.T_from_to, S), nullptr, a.data(), a.data() + 3, b.data(), b.data() + 3);
  }
  for (auto& [id, v] : x) problem.SetManifold(v.data() + 3, qm);
  problem.SetParameterBlockConstant(x.begin()->second.data());
  problem.SetParameterBlockConstant(x.begin()->second.data() + 3);
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
  so.max_num_iterations = 200;
  so.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  PoseMap out;
  for (const auto& [id, v] : x) out[id] = pose(v.data());
  return out;
}

Params g2oParams() {
  Params p;
  p.gravity = p.gps = p.tilt_offset = false;
  p.odometry_sigma_floor_m = p.odometry_sigma_floor_rad = 1e-9;
  p.odometry_sigma_per_m = p.odometry_sigma_rad_per_m = 0;
  p.prior_sigma_m = p.prior_sigma_yaw_rad = p.prior_sigma_tilt_rad_without_gravity = 1e-6;
  p.loop_cauchy = 0;  // the file's problem, not a robust one
  p.loop_gate_chi2 = p.loop_retract_chi2 = 1e300;
  p.loop_drift_per_m = p.loop_drift_rad_per_m = 0;
  return p;
}

std::vector<double> replayG2o(const G2oGraph& g, PoseGraph& graph) {
  std::map<int64_t, std::vector<const G2oEdge*>> loops_at;
  std::map<int64_t, const G2oEdge*> odometry_to;
  for (const auto& e : g.edges) {
    if (e.to == e.from + 1) odometry_to[e.to] = &e;
    else loops_at[std::max(e.from, e.to)].push_back(&e);
  }
  std::vector<double> ms;
  ms.reserve(g.vertices.size());
  Eigen::Isometry3d T_odom = g.vertices.front().T;
  for (const auto& v : g.vertices) {
    NewValues values;
    Keyframe k;
    k.id = v.id;
    k.utime = v.id * 100'000;
    if (auto o = odometry_to.find(v.id); o != odometry_to.end()) {
      T_odom = T_odom * o->second->T_from_to;
      k.rel_covariance = o->second->information.inverse();
    }
    k.T_odom_body = T_odom;
    values.keyframes.push_back(k);
    NewFactors f;
    for (const G2oEdge* e : loops_at[v.id]) {
      LoopClosure& l = f.loops.emplace_back();
      l.from_id = e->from;
      l.to_id = e->to;
      l.T_from_to = e->T_from_to;
      l.covariance = e->information.inverse();
    }
    ms.push_back(graph.update(f, values).ms);
  }
  graph.finish();
  return ms;
}

PoseMap posesOf(const PoseGraph& graph) {
  PoseMap out;
  for (int64_t id : graph.ids()) out[id] = *graph.pose(id);
  return out;
}

}  // namespace gcslam::graph
