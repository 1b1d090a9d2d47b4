# gcslam::scancontext (core, no LCM), gcslam::scancontext_node and gcslam-scancontext.
# PCL only in verify.cpp (its headers are slow to compile).
find_package(PCL 1.13 REQUIRED COMPONENTS common filters kdtree search features registration)
find_package(nanoflann 1.4 REQUIRED)

gcslam_add_library(scancontext
  SOURCES src/database.cpp src/descriptor.cpp src/detector.cpp src/icp.cpp src/prior_map.cpp src/verify.cpp
  PUBLIC gcslam::common
  PRIVATE gcslam::mapping nanoflann::nanoflann mrpt::topography ${PCL_LIBRARIES})
target_include_directories(gcslam_scancontext SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
# GCC 12 reports Eigen's umeyama (instantiated by PCL's registration) as reading past a vector:
# a known false positive of -Warray-bounds with SSE loads, in headers we do not own.
set_source_files_properties(src/verify.cpp PROPERTIES COMPILE_OPTIONS -Wno-array-bounds)
gcslam_add_module_node(scancontext SOURCES src/node.cpp MAIN app/main.cpp)

if(GCSLAM_BUILD_TESTS)
  add_subdirectory(tests)
endif()
