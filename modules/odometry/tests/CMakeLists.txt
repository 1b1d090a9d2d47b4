gcslam_add_test(gcslam_odometry_tests SOURCES test_odometry.cpp test_elevation.cpp
  LIBS gcslam::odometry gcslam::simulator gcslam::eval gcslam::io TIMEOUT 600)
gcslam_add_test(gcslam_odometry_node_tests SOURCES test_node.cpp
  LIBS gcslam::odometry_node gcslam::simulator)
