# A ROS 2 bag writer for the tests, the benchmarks and the fuzzers' seeds (not part of gcslam).
add_library(gcslam_ros2_bag_writer STATIC ros2_bag_writer.cpp)
gcslam_set_target_options(gcslam_ros2_bag_writer)
target_include_directories(gcslam_ros2_bag_writer PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(gcslam_ros2_bag_writer PUBLIC gcslam::io PRIVATE SQLite::SQLite3 PkgConfig::ZSTD PkgConfig::LZ4 ZLIB::ZLIB)

gcslam_add_test(gcslam_io_tests
  SOURCES test_rawlog.cpp test_read_ahead.cpp test_kitti.cpp test_mrpt_samples.cpp test_rosbag.cpp test_ros2bag.cpp
  LIBS gcslam::io gcslam_rosbag_deps mrpt::obs mrpt::io mrpt::serialization gcslam_ros2_bag_writer
       gcslam::simulator SQLite::SQLite3)
