gcslam_add_test(gcslam_odometry_tests SOURCES test_odometry.cpp
  LIBS gcslam::odometry gcslam::simulator gcslam::eval gcslam::io TIMEOUT 600)
