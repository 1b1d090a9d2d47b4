# gcslam::lcm, the LCM layer (nodes, apps and the runtime only; a module's core never includes
# it, tests/structure checks): one validated conversion per message type, the wire-size check
# before every decode, the node base, the stack config every process loads and the modules' main.
gcslam_add_library(lcm
  SOURCES src/convert.cpp src/wire.cpp src/module_main.cpp src/node.cpp src/stack_config.cpp
  PUBLIC gcslam::common gcslam::lcmtypes lcm::lcm
  PRIVATE CLI11::CLI11)
# The generated list of this build's modules (gcslam_write_stack_modules, top level).
target_include_directories(gcslam_lcm PRIVATE ${CMAKE_BINARY_DIR}/gen)

if(GCSLAM_BUILD_TESTS)
  add_subdirectory(tests)
endif()
