gcslam_add_test(gcslam_runtime_tests SOURCES test_input.cpp LIBS gcslam::runtime)
