// gcslam-odometry: the LIO front-end as its own process.
#include "gcslam/lcm/module_main.hpp"
#include "gcslam/odometry/node.hpp"

int main(int argc, char** argv) {
  return gcslam::lcm::runModuleMain(argc, argv, "odometry", "GC-SLAM LiDAR-inertial odometry",
                               gcslam::odometry::makeNode);
}
