# gcslam::common: plain C++ helpers with no LCM include (usable by every module core).
add_library(gcslam_common
  src/config.cpp
  src/fs.cpp
  src/log.cpp
  src/se3.cpp
  src/time.cpp
  src/trajectory.cpp
  src/types.cpp
  src/validate.cpp)
add_library(gcslam::common ALIAS gcslam_common)
gcslam_set_target_options(gcslam_common)
target_include_directories(gcslam_common PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(gcslam_common PUBLIC Eigen3::Eigen mrpt::containers mrpt::poses
                                           mrpt::core)

# gcslam::lcm: message conversions, wire-size validation and the node base (nodes and apps only).
add_library(gcslam_lcm
  src/lcm_convert.cpp
  src/lcm_wire.cpp
  src/node.cpp)
add_library(gcslam::lcm ALIAS gcslam_lcm)
gcslam_set_target_options(gcslam_lcm)
target_link_libraries(gcslam_lcm PUBLIC gcslam::common gcslam::lcmtypes lcm::lcm)

if(GCSLAM_BUILD_TESTS)
  add_subdirectory(tests)
endif()
