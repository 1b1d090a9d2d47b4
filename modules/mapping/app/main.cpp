// gcslam-mapping: the maps (keyframe store, point-cloud map, OctoMap) as their own process.
#include "gcslam/lcm/module_main.hpp"
#include "gcslam/mapping/node.hpp"

int main(int argc, char** argv) {
  return gcslam::lcm::runModuleMain(argc, argv, "mapping", "GC-SLAM mapping (point-cloud map and OctoMap)",
                               gcslam::mapping::makeNode);
}
