#pragma once
// Reading a 3D pose graph in g2o's text format (VERTEX_SE3:QUAT, EDGE_SE3:QUAT), for the
// benchmark and the tests on real pose graphs. Edge information matrices are the file's upper
// triangle in its order (x y z qx qy qz), used as the between factor's information.
#include <Eigen/Geometry>
#include <filesystem>
#include <map>
#include <vector>

#include "gcslam/graph/graph.hpp"

namespace gcslam::graph {

struct G2oVertex {
  int64_t id = 0;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
};

struct G2oEdge {
  int64_t from = 0, to = 0;
  Eigen::Isometry3d T_from_to = Eigen::Isometry3d::Identity();
  Eigen::Matrix<double, 6, 6> information = Eigen::Matrix<double, 6, 6>::Identity();
};

struct G2oGraph {
  std::vector<G2oVertex> vertices;  ///< sorted by id
  std::vector<G2oEdge> edges;       ///< in file order
};

/// Throws std::runtime_error naming the file and line on malformed input.
G2oGraph readG2o(const std::filesystem::path& path);

/// Poses by id.
using PoseMap = std::map<int64_t, Eigen::Isometry3d>;

/// The sum over the file's edges of the squared whitened between residual (the graph's
/// BetweenCost with the file's information) at `poses`.
double g2oChi2(const G2oGraph& g, const PoseMap& poses);

/// One standard solve of the whole file (as Ceres' pose_graph_3d example): the file's poses as
/// the start, the first held, sparse Cholesky, up to 200 iterations.
PoseMap solveG2oAtOnce(const G2oGraph& g);

/// Graph settings that make a PoseGraph the file's problem: no gravity, GPS or tilt block, the
/// file's information unfloored, the first pose held, every loop trusted (no gate, no loss).
Params g2oParams();

/// Feeds the file to `graph` as a robot would: the poses in id order, each with its odometry
/// edge (from the previous id) and the loop edges that end at it; then `finish()`. Returns the
/// time of each update [ms].
std::vector<double> replayG2o(const G2oGraph& g, PoseGraph& graph);

/// The graph's estimate by id.
PoseMap posesOf(const PoseGraph& graph);

}  // namespace gcslam::graph
