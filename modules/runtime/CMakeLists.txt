# gcslam::runtime: module registry, input streams, the offline runner and the launcher.
add_library(gcslam_runtime
  src/input.cpp
  src/launch.cpp
  src/modules.cpp
  src/params.cpp
  src/player.cpp
  src/runner.cpp)
add_library(gcslam::runtime ALIAS gcslam_runtime)
gcslam_set_target_options(gcslam_runtime)
target_include_directories(gcslam_runtime PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(gcslam_runtime PUBLIC gcslam::lcm gcslam::io gcslam::eval gcslam::simulator
                                            gcslam::odometry_node
                                     PRIVATE nlohmann_json::nlohmann_json)

add_executable(gcslam app/main.cpp)
gcslam_set_target_options(gcslam)
target_link_libraries(gcslam PRIVATE gcslam::runtime CLI11::CLI11)

if(GCSLAM_BUILD_TESTS)
  add_subdirectory(tests)
endif()
