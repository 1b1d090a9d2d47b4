# gcslam::runtime: module registry, input streams, the offline runner and the launcher; the
# `gcslam` command and `gcslam-player`. The top of the layering: it links every module's node.
# gcslam run's cut format on its own (docs/DECISIONS.md 79), so that the checkpoint fuzz harness
# reads it without the whole stack.
gcslam_add_library(run_cut SOURCES src/run_cut.cpp PUBLIC gcslam::lcm)

gcslam_add_library(runtime
  SOURCES src/input.cpp src/launch.cpp src/map_eval.cpp src/modules.cpp src/player.cpp src/recorder.cpp src/merge.cpp src/module_thread.cpp src/runner.cpp src/session.cpp
  PUBLIC gcslam::lcm gcslam::run_cut gcslam::io gcslam::eval gcslam::simulator gcslam::odometry_node gcslam::gravity_node
                gcslam::scancontext_node gcslam::graph_node
                gcslam::mapping_node gcslam::drivers
  PRIVATE nlohmann_json::nlohmann_json)

add_executable(gcslam app/main.cpp)
gcslam_set_target_options(gcslam)
target_link_libraries(gcslam PRIVATE gcslam::runtime CLI11::CLI11)

add_executable(gcslam-player app/player_main.cpp)
gcslam_set_target_options(gcslam-player)
target_link_libraries(gcslam-player PRIVATE gcslam::runtime CLI11::CLI11)

if(GCSLAM_BUILD_TESTS)
  add_subdirectory(tests)
endif()
