gcslam_add_test(gcslam_common_tests
  SOURCES test_checkpoint.cpp test_config.cpp test_key_flags.cpp test_se3_time.cpp test_trajectory.cpp test_validate.cpp
  LIBS gcslam::common)
