gcslam_add_test(gcslam_view_tests SOURCES test_protocol.cpp test_scene.cpp test_server.cpp
  LIBS gcslam::view_node civetweb::civetweb TIMEOUT 300)
