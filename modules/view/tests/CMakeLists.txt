find_package(PNG REQUIRED)
gcslam_add_test(gcslam_view_tests SOURCES test_protocol.cpp test_scene.cpp test_server.cpp
  LIBS gcslam::view_node civetweb::civetweb TIMEOUT 300)
# Runs the stack and headless Chromium (scripts/setup installs it).
gcslam_add_test(gcslam_view_browser_tests SOURCES test_view_browser.cpp
  LIBS gcslam::view gcslam::mapping PNG::PNG TIMEOUT 900)
