// gcslam-odometry: the LIO front-end as its own process.
#include "gcslam/common/module_main.hpp"
#include "gcslam/odometry/node.hpp"

int main(int argc, char** argv) {
  return gcslam::runModuleMain(argc, argv, "odometry", "GC-SLAM LiDAR-inertial odometry",
                               gcslam::odometry::makeNode);
}
