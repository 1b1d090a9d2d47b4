#pragma once
// Reading a 3D pose graph in g2o's text format (VERTEX_SE3:QUAT, EDGE_SE3:QUAT), for the
// benchmark and the tests on real pose graphs. Edge information matrices are the file's upper
// triangle in its order (x y z qx qy qz), used as the between factor's information.
#include <Eigen/Geometry>
#include <filesystem>
#include <vector>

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

}  // namespace gcslam::graph
