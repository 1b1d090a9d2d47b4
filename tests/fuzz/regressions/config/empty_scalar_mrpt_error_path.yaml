# KITTI raw: Velodyne HDL-64E (10 Hz) with the OXTS RT3003 GPS/INS (synced at 10 Hz).
# Sections: modules (which run), channels (LCM channel names), runtime; one section per module
# as modules land. Unknown or mistyped keys are an error.

# Modules that run, in pipeline order; `--modules a,b` overrides the list.
modules: [odometry, gravity, scancontext, graph, mapping]

channels:
  lidar: GCSLAM_LIDAR        # gcslam/lidar_scan_t
  imu: GCSLAM_IMU            # gcslam/imu_t
  wheel: GCSLAM_WHEEL        # gcslam/wheel_odom_t
  gps: GCSLAM_GPS            # gcslam/gps_fix_t
  odometry:s ~1.2 m per scan: a keyframe every 2 m.
odometry:
  keyframe_distance_m: 2.0
  scan_plane_voxel_m: 0.6
  features:
    # No features on silhouettes either (ion_jump_m: 0.5

# Gravity extractor (modules/gravity/README.md lists every key). KITTI's OXTS is 10 Hz: a
# window of at least 3 s holds 30 samples.
gravity: {}

# Loop closure (modules/scancontext/README.md lists every key): Scan Context descriptors and
# keyframes near the optimised pose, each candidate verified by registering the two submaps.
# graph.loops switches their use in the graph.
scancontext:
  sensor_height_m: 1.23   # [m] the OXTS IMU is 0.93 m above the road, plus 0.3 m: the ground just above 0

# Pose graph (modules/graph/README.md lists every key). The OXTS GPS/INS sits at the IMU: no
# lever arm. Without GPS: --set graph.gps=false.
graph:
  gps_lever_arm: [0, 0, 0]

# Maps (modules/mapping/README.md lists every key): keyframe store, map.pcd, map.bt, GCSLAM_OCTOMAP.
mapping:
  sensor_origin_m: [0.81, -0.32, 0.80]   # [m] the HDL-64E in the IMU frame (-R^T T of calib_imu_to_velo.txt)
