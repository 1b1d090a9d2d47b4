# gcslam::common: plain C++ helpers with no LCM include (usable by every module core). The LCM
# layer (message conversions, wire checks, the node base, the stack config, the modules' main) is
# gcslam::lcm, in lcm/.
gcslam_add_library(common
  SOURCES src/config.cpp src/fs.cpp src/log.cpp src/se3.cpp src/so3.cpp src/time.cpp
          src/stop.cpp src/checkpoint.cpp src/checkpoint_writer.cpp src/state_io.cpp src/trajectory.cpp src/types.cpp src/validate.cpp src/lcm_log.cpp src/alloc_guard.cpp src/elevation.cpp
  PUBLIC Eigen3::Eigen mrpt::containers mrpt::poses mrpt::core Threads::Threads
  PRIVATE PkgConfig::LIBYAML ZLIB::ZLIB)

if(GCSLAM_BUILD_TESTS)
  add_subdirectory(tests)
endif()
