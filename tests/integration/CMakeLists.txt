add_executable(gcslam_integration_tests test_run.cpp test_multiprocess.cpp)
gcslam_set_target_options(gcslam_integration_tests)
target_link_libraries(gcslam_integration_tests PRIVATE gcslam::io gcslam::lcm nlohmann_json::nlohmann_json GTest::gtest_main)
target_include_directories(gcslam_integration_tests PRIVATE ${CMAKE_SOURCE_DIR}/tests/common)
target_compile_definitions(gcslam_integration_tests PRIVATE
  GCSLAM_BIN_DIR="${CMAKE_BINARY_DIR}/bin"
  GCSLAM_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
  GCSLAM_DATA_DIR_DEFAULT="${GCSLAM_DATA_DIR_DEFAULT}")
add_dependencies(gcslam_integration_tests gcslam gcslam-player)
gtest_discover_tests(gcslam_integration_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
