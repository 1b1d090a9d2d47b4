// gcslam-gravity: the gravity extractor as its own process.
#include "gcslam/lcm/module_main.hpp"
#include "gcslam/gravity/node.hpp"

int main(int argc, char** argv) {
  return gcslam::lcm::runModuleMain(argc, argv, "gravity", "GC-SLAM gravity extractor", gcslam::gravity::makeNode);
}
