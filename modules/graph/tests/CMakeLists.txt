gcslam_add_test(gcslam_graph_tests SOURCES test_factors.cpp test_graph.cpp test_joint.cpp LIBS gcslam::graph TIMEOUT 600)
