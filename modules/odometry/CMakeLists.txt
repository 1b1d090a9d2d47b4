# gcslam::odometry (core, no LCM), gcslam::odometry_node and gcslam-odometry.
find_package(Ceres 2 REQUIRED)
find_package(nanoflann 1.4 REQUIRED)

gcslam_add_library(odometry
  SOURCES src/elevation.cpp src/flat_grid.cpp src/features.cpp src/local_map.cpp src/odometry.cpp src/prediction.cpp
          src/preintegration.cpp src/registration.cpp
  PUBLIC gcslam::common
  PRIVATE Ceres::ceres nanoflann::nanoflann)
gcslam_add_module_node(odometry SOURCES src/node.cpp MAIN app/main.cpp)

if(GCSLAM_BUILD_TESTS)
  add_subdirectory(tests)
endif()
