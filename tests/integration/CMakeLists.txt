set(integration_libs gcslam::io gcslam::lcm gcslam::simulator gcslam_rosbag_deps nlohmann_json::nlohmann_json gcslam_ros2_bag_writer)
set(integration_bins gcslam_lcmtypes_jar gcslam gcslam-player gcslam-odometry gcslam-gravity gcslam-scancontext gcslam-graph
    gcslam-mapping)
gcslam_add_test(gcslam_integration_tests SOURCES test_run.cpp test_hardening.cpp test_run_resume.cpp test_sessions.cpp
  test_merge.cpp test_ros2_input.cpp
  LIBS ${integration_libs} TIMEOUT 600)
add_dependencies(gcslam_integration_tests ${integration_bins})
# The stack live at real time (gcslam launch, every module its own process): each test has the
# two cores to itself (PROCESSORS 2 under ctest -j2), since a run beside another that takes a
# core falls seconds behind the sensor and its figures measure the machine's load, not the
# stack (a faults test beside the KITTI run: the uninterrupted ATE three times its own).
gcslam_add_test(gcslam_live_tests SOURCES test_live.cpp test_faults.cpp test_multiprocess.cpp
  LIBS ${integration_libs} TIMEOUT 600 PROCESSORS 2)
add_dependencies(gcslam_live_tests ${integration_bins})
