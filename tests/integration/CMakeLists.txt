gcslam_add_test(gcslam_integration_tests SOURCES test_run.cpp test_multiprocess.cpp test_hardening.cpp test_live.cpp test_faults.cpp test_run_resume.cpp
  test_sessions.cpp test_merge.cpp test_ros2_input.cpp
  LIBS gcslam::io gcslam::lcm gcslam::simulator gcslam_rosbag_deps nlohmann_json::nlohmann_json gcslam_ros2_bag_writer TIMEOUT 600)
add_dependencies(gcslam_integration_tests gcslam_lcmtypes_jar gcslam gcslam-player gcslam-odometry gcslam-gravity gcslam-scancontext gcslam-graph gcslam-mapping)
