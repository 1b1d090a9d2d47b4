# gcslam::graph (core, no LCM), gcslam::graph_node and gcslam-graph.
find_package(Ceres 2 REQUIRED)

gcslam_add_library(graph
  SOURCES src/backend.cpp src/g2o.cpp src/graph.cpp
  PUBLIC gcslam::common Ceres::ceres
  PRIVATE mrpt::topography)
gcslam_add_module_node(graph SOURCES src/node.cpp MAIN app/main.cpp)

if(GCSLAM_BUILD_TESTS)
  add_subdirectory(tests)
endif()
