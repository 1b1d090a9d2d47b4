# Benchmark programs: they print figures and never pass or fail on time (docs/BENCHMARKS.md).
find_package(benchmark REQUIRED)

add_executable(bench_lcm_cloud bench_lcm_cloud.cpp)
gcslam_set_target_options(bench_lcm_cloud)
target_link_libraries(bench_lcm_cloud PRIVATE gcslam::runtime benchmark::benchmark)

add_executable(bench_kitti_import bench_kitti_import.cpp)
gcslam_set_target_options(bench_kitti_import)
target_link_libraries(bench_kitti_import PRIVATE gcslam::io)
target_compile_definitions(bench_kitti_import PRIVATE GCSLAM_DATA_DIR_DEFAULT="${GCSLAM_DATA_DIR_DEFAULT}")
target_include_directories(bench_kitti_import PRIVATE ${CMAKE_SOURCE_DIR}/tests/common)

add_executable(bench_player bench_player.cpp)
gcslam_set_target_options(bench_player)
target_link_libraries(bench_player PRIVATE gcslam::runtime)

add_executable(bench_simulator bench_simulator.cpp)
gcslam_set_target_options(bench_simulator)
target_link_libraries(bench_simulator PRIVATE gcslam::simulator)

add_executable(bench_odometry bench_odometry.cpp)
gcslam_set_target_options(bench_odometry)
target_link_libraries(bench_odometry PRIVATE gcslam::odometry gcslam::simulator gcslam::eval gcslam::io)
target_compile_definitions(bench_odometry PRIVATE GCSLAM_DATA_DIR_DEFAULT="${GCSLAM_DATA_DIR_DEFAULT}")
target_include_directories(bench_odometry PRIVATE ${CMAKE_SOURCE_DIR}/tests/common)

add_executable(bench_elevation bench_elevation.cpp)
gcslam_set_target_options(bench_elevation)
target_link_libraries(bench_elevation PRIVATE gcslam::odometry gcslam::io)
target_compile_definitions(bench_elevation PRIVATE GCSLAM_DATA_DIR_DEFAULT="${GCSLAM_DATA_DIR_DEFAULT}")
target_include_directories(bench_elevation PRIVATE ${CMAKE_SOURCE_DIR}/tests/common)

add_executable(bench_graph bench_graph.cpp)
gcslam_set_target_options(bench_graph)
target_link_libraries(bench_graph PRIVATE gcslam::graph nlohmann_json::nlohmann_json)
target_include_directories(bench_graph PRIVATE ${CMAKE_SOURCE_DIR}/modules/graph/tests)

add_executable(bench_scancontext bench_scancontext.cpp)
gcslam_set_target_options(bench_scancontext)
target_link_libraries(bench_scancontext PRIVATE gcslam::scancontext gcslam::io nlohmann_json::nlohmann_json)
target_compile_definitions(bench_scancontext PRIVATE GCSLAM_DATA_DIR_DEFAULT="${GCSLAM_DATA_DIR_DEFAULT}")
target_include_directories(bench_scancontext PRIVATE ${CMAKE_SOURCE_DIR}/tests/common)

add_executable(bench_mapping bench_mapping.cpp)
gcslam_set_target_options(bench_mapping)
target_link_libraries(bench_mapping PRIVATE gcslam::mapping gcslam::eval CLI11::CLI11)

add_executable(bench_validation bench_validation.cpp)
gcslam_set_target_options(bench_validation)
target_link_libraries(bench_validation PRIVATE gcslam::io gcslam::lcm)
target_compile_definitions(bench_validation PRIVATE GCSLAM_DATA_DIR_DEFAULT="${GCSLAM_DATA_DIR_DEFAULT}")
target_include_directories(bench_validation PRIVATE ${CMAKE_SOURCE_DIR}/tests/common)

add_executable(bench_live bench_live.cpp)
gcslam_set_target_options(bench_live)
target_link_libraries(bench_live PRIVATE gcslam::lcmtypes nlohmann_json::nlohmann_json)

add_executable(bench_view bench_view.cpp)
gcslam_set_target_options(bench_view)
target_link_libraries(bench_view PRIVATE gcslam::view gcslam::mapping gcslam::eval CLI11::CLI11)

add_executable(bench_ros2bag bench_ros2bag.cpp)
gcslam_set_target_options(bench_ros2bag)
target_link_libraries(bench_ros2bag PRIVATE gcslam::io gcslam::simulator gcslam_ros2_bag_writer gcslam_rosbag_deps)

# scripts/bench's tables, plots and results.json (bench/results/results.hpp: the work folder).
add_library(gcslam_bench_results STATIC results/collect.cpp results/tables.cpp results/plots.cpp)
gcslam_set_target_options(gcslam_bench_results)
target_link_libraries(gcslam_bench_results PUBLIC gcslam::eval gcslam::io nlohmann_json::nlohmann_json)
target_include_directories(gcslam_bench_results PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/results)
add_executable(bench_realtime bench_realtime.cpp)
gcslam_set_target_options(bench_realtime)
target_link_libraries(bench_realtime PRIVATE gcslam_bench_results CLI11::CLI11)
add_executable(bench_results results/main.cpp)
gcslam_set_target_options(bench_results)
target_link_libraries(bench_results PRIVATE gcslam_bench_results CLI11::CLI11)

# scripts/bench end to end at its smoke size, and the tables from known trajectories (label
# bench; the two cores to itself, since the suite runs the stack one run after another).
if(GCSLAM_BUILD_TESTS)
  gcslam_add_test(gcslam_bench_tests SOURCES tests/test_bench.cpp LIBS gcslam_bench_results TIMEOUT 900 PROCESSORS 2
    LABELS bench)
  add_dependencies(gcslam_bench_tests gcslam bench_graph bench_scancontext bench_results gcslam-player)
endif()
