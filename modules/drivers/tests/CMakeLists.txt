gcslam_add_test(gcslam_drivers_tests SOURCES test_velodyne.cpp test_nmea_imu.cpp
  LIBS gcslam::drivers gcslam::simulator gcslam::lcm util TIMEOUT 600)
add_dependencies(gcslam_drivers_tests gcslam-driver-velodyne gcslam-driver-gps gcslam-driver-imu gcslam-driver-sim)
