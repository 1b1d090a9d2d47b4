# gcslam::simulator: worlds, trajectories and sensor models; streams events like any driver.
find_package(embree 3 REQUIRED)

gcslam_add_library(simulator
  SOURCES src/route.cpp src/sensors.cpp src/simulator.cpp src/trajectory.cpp src/world.cpp
  PUBLIC gcslam::common gcslam::io
  PRIVATE embree mrpt::topography)

if(GCSLAM_BUILD_TESTS)
  add_subdirectory(tests)
endif()
