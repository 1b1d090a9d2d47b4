gcslam_add_test(gcslam_gravity_tests SOURCES test_gravity.cpp
  LIBS gcslam::gravity gcslam::odometry gcslam::simulator gcslam::eval TIMEOUT 600)
