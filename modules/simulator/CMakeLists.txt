# gcslam::simulator: worlds, trajectories and sensor models; streams events like any driver.
find_package(embree 3 REQUIRED)

add_library(gcslam_simulator
  src/route.cpp
  src/sensors.cpp
  src/simulator.cpp
  src/trajectory.cpp
  src/world.cpp)
add_library(gcslam::simulator ALIAS gcslam_simulator)
gcslam_set_target_options(gcslam_simulator)
target_include_directories(gcslam_simulator PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(gcslam_simulator PUBLIC gcslam::common gcslam::io PRIVATE embree mrpt::topography)

if(GCSLAM_BUILD_TESTS)
  add_subdirectory(tests)
endif()
