# examples/planner_client: how a planner uses GCSLAM_OCTOMAP (library, executable, test).
find_package(octomap 1.9 REQUIRED)
add_library(gcslam_planner_client planner_client.cpp)
gcslam_set_target_options(gcslam_planner_client)
target_include_directories(gcslam_planner_client PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_include_directories(gcslam_planner_client SYSTEM PUBLIC ${OCTOMAP_INCLUDE_DIRS})
target_link_libraries(gcslam_planner_client PUBLIC gcslam::lcm ${OCTOMAP_LIBRARIES})

add_executable(gcslam-planner-client main.cpp)
gcslam_set_target_options(gcslam-planner-client)
target_link_libraries(gcslam-planner-client PRIVATE gcslam_planner_client CLI11::CLI11)

if(GCSLAM_BUILD_TESTS)
  gcslam_add_test(gcslam_planner_client_tests SOURCES test_planner_client.cpp
    LIBS gcslam_planner_client gcslam::mapping_node gcslam::simulator TIMEOUT 300)
endif()
