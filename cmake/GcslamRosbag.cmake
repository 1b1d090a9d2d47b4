# ROS1 bag access without a ROS install. rosbag_storage.pc is broken on Debian 12 and
# find_package(rosbag_storage) drags in ament, so find headers and libraries by path.
find_path(ROSBAG_INCLUDE_DIR rosbag/bag.h REQUIRED)
find_path(SENSOR_MSGS_INCLUDE_DIR sensor_msgs/PointCloud2.h REQUIRED)
set(_rosbag_libs rosbag_storage roscpp_serialization rostime cpp_common console_bridge)
set(ROSBAG_LIBRARIES)
foreach(lib ${_rosbag_libs})
  find_library(ROSBAG_${lib}_LIBRARY ${lib} REQUIRED)
  list(APPEND ROSBAG_LIBRARIES ${ROSBAG_${lib}_LIBRARY})
endforeach()
if(NOT TARGET gcslam_rosbag_deps)
  add_library(gcslam_rosbag_deps INTERFACE)
  target_include_directories(gcslam_rosbag_deps SYSTEM INTERFACE
    ${ROSBAG_INCLUDE_DIR} ${SENSOR_MSGS_INCLUDE_DIR}
    /usr/include/pluginlib /usr/include/class_loader /usr/include/ament_index_cpp
    /usr/include/rcpputils /usr/include/rcutils)
  target_link_libraries(gcslam_rosbag_deps INTERFACE ${ROSBAG_LIBRARIES})
endif()
