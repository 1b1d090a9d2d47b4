# gcslam::graph (core, no LCM), gcslam::graph_node and gcslam-graph.
find_package(Ceres 2 REQUIRED)

gcslam_add_library(graph
  SOURCES src/backend.cpp src/g2o.cpp src/global_solve.cpp src/joint.cpp src/gps_gate.cpp src/graph.cpp src/params.cpp src/solve.cpp
          src/tilt_offset.cpp
  PUBLIC gcslam::common Ceres::ceres
  PRIVATE mrpt::topography)
gcslam_add_module_node(graph SOURCES src/node.cpp MAIN app/main.cpp)

if(GCSLAM_BUILD_TESTS)
  add_subdirectory(tests)
endif()
