// gcslam-graph: the pose graph as its own process.
#include "gcslam/lcm/module_main.hpp"
#include "gcslam/graph/node.hpp"

int main(int argc, char** argv) {
  return gcslam::lcm::runModuleMain(argc, argv, "graph", "GC-SLAM pose graph (gravity, GPS, loops)",
                               gcslam::graph::makeNode);
}
