gcslam_add_test(gcslam_mapping_tests SOURCES test_mapping.cpp
  LIBS gcslam::mapping gcslam::simulator TIMEOUT 600)
