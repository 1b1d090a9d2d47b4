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
target_link_libraries(bench_mapping PRIVATE gcslam::mapping CLI11::CLI11)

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
