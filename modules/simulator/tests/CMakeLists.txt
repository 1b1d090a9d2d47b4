gcslam_add_test(gcslam_simulator_tests SOURCES test_simulator.cpp
  LIBS gcslam::simulator mrpt::topography)
