// gcslam-scancontext: the loop detector as its own process.
#include "gcslam/lcm/module_main.hpp"
#include "gcslam/scancontext/node.hpp"

int main(int argc, char** argv) {
  return gcslam::lcm::runModuleMain(argc, argv, "scancontext", "GC-SLAM loop detector (Scan Context)",
                               gcslam::scancontext::makeNode);
}
