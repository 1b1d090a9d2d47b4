# The message set; a released type is frozen (lcmtypes/README.md).
set(gcslam_lcm_files
  gcslam_lidar_scan_t.lcm
  gcslam_imu_t.lcm
  gcslam_wheel_odom_t.lcm
  gcslam_gps_fix_t.lcm
  gcslam_odometry_t.lcm
  gcslam_keyframe_t.lcm
  gcslam_gravity_t.lcm
  gcslam_loop_t.lcm
  gcslam_path_t.lcm
  gcslam_pose_t.lcm
  gcslam_octomap_t.lcm
  gcslam_status_t.lcm
  gcslam_status2_t.lcm
  gcslam_map_match_t.lcm)
gcslam_lcm_generate(gcslam_lcmtypes gcslam ${gcslam_lcm_files})
add_library(gcslam::lcmtypes ALIAS gcslam_lcmtypes)

# The same types for Java: lcm-spy decodes every GCSLAM channel with them (`gcslam spy`).
gcslam_lcm_generate_jar(gcslam_lcmtypes_jar gcslam ${gcslam_lcm_files})
