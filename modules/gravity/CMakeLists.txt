# gcslam::gravity (core, no LCM), gcslam::gravity_node and gcslam-gravity.
gcslam_add_library(gravity SOURCES src/gravity.cpp PUBLIC gcslam::common)
gcslam_add_module_node(gravity SOURCES src/node.cpp MAIN app/main.cpp)

if(GCSLAM_BUILD_TESTS)
  add_subdirectory(tests)
endif()
