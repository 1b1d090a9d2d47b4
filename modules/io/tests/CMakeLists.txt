gcslam_add_test(gcslam_io_tests
  SOURCES test_rawlog.cpp test_kitti.cpp test_mrpt_samples.cpp test_rosbag.cpp
  LIBS gcslam::io gcslam_rosbag_deps mrpt::obs mrpt::io mrpt::serialization)
