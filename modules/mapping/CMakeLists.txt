# gcslam::mapping (core, no LCM), gcslam::mapping_node and gcslam-mapping.
# PCL only in point_map.cpp (its headers are slow to compile); OctoMap's are light.
find_package(PCL 1.13 REQUIRED COMPONENTS common filters io)
find_package(octomap 1.9 REQUIRED)

gcslam_add_library(mapping
  SOURCES src/keyframe_store.cpp src/map_accuracy.cpp src/map_files.cpp src/mapper.cpp src/occupancy.cpp src/point_map.cpp
  PUBLIC gcslam::common ${OCTOMAP_LIBRARIES}
  PRIVATE gcslam::eval ${PCL_LIBRARIES})
target_include_directories(gcslam_mapping SYSTEM PUBLIC ${OCTOMAP_INCLUDE_DIRS})
target_include_directories(gcslam_mapping SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
gcslam_add_module_node(mapping SOURCES src/node.cpp MAIN app/main.cpp)

if(GCSLAM_BUILD_TESTS)
  add_subdirectory(tests)
endif()
