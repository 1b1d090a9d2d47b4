# gcslam::common: plain C++ helpers with no LCM include (usable by every module core).
gcslam_add_library(common
  SOURCES src/config.cpp src/fs.cpp src/log.cpp src/se3.cpp src/so3.cpp src/time.cpp
          src/trajectory.cpp src/types.cpp src/validate.cpp src/lcm_log.cpp src/alloc_guard.cpp
  PUBLIC Eigen3::Eigen mrpt::containers mrpt::poses mrpt::core Threads::Threads
  PRIVATE PkgConfig::LIBYAML)

# gcslam::lcm, the common LCM layer (nodes and apps only): message conversions, wire-size
# validation, the node base, the stack config every process loads and the modules' main.
gcslam_add_library(lcm
  SOURCES src/lcm_convert.cpp src/lcm_wire.cpp src/module_main.cpp src/node.cpp
          src/stack_config.cpp
  PUBLIC gcslam::common gcslam::lcmtypes lcm::lcm
  PRIVATE CLI11::CLI11)
# The generated list of this build's modules (gcslam_write_stack_modules, top level).
target_include_directories(gcslam_lcm PRIVATE ${CMAKE_BINARY_DIR}/gen)

if(GCSLAM_BUILD_TESTS)
  add_subdirectory(tests)
endif()
