#include "gcslam/graph/g2o.hpp"

#include <algorithm>
#include <fstream>
#include <sstream>
#include <stdexcept>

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

}  // namespace gcslam::graph
