add_executable(gcslam_io_tests
  test_rawlog.cpp
  test_kitti.cpp
  test_mrpt_samples.cpp
  test_rosbag.cpp)
gcslam_set_target_options(gcslam_io_tests)
target_link_libraries(gcslam_io_tests PRIVATE gcslam::io gcslam_rosbag_deps GTest::gtest_main)
target_include_directories(gcslam_io_tests PRIVATE ${CMAKE_SOURCE_DIR}/tests/common)
target_compile_definitions(gcslam_io_tests PRIVATE
  GCSLAM_DATA_DIR_DEFAULT="${GCSLAM_DATA_DIR_DEFAULT}")
gtest_discover_tests(gcslam_io_tests DISCOVERY_TIMEOUT 60)
