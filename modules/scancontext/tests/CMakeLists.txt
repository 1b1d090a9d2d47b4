gcslam_add_test(gcslam_scancontext_tests SOURCES test_scancontext.cpp
  LIBS gcslam::scancontext gcslam::simulator gcslam::io TIMEOUT 600)
