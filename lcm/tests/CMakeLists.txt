gcslam_add_test(gcslam_lcm_tests
  SOURCES test_wire.cpp test_convert.cpp test_node.cpp test_fixture_log.cpp test_lcm_log.cpp
          test_stack_config.cpp
  LIBS gcslam::lcm gcslam_fixture)
target_compile_definitions(gcslam_lcm_tests PRIVATE
  GCSLAM_FIXTURE_DIR="${CMAKE_SOURCE_DIR}/tests/data")

# The fixture messages, and the tool that writes the committed fixture log from them.
add_library(gcslam_fixture STATIC fixture_messages.cpp)
gcslam_set_target_options(gcslam_fixture)
target_link_libraries(gcslam_fixture PUBLIC gcslam::lcm)
target_include_directories(gcslam_fixture PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
add_executable(gcslam-write-fixture-log write_fixture_log.cpp)
gcslam_set_target_options(gcslam-write-fixture-log)
target_link_libraries(gcslam-write-fixture-log PRIVATE gcslam_fixture)
