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
  odometry: GCSLAM_ODOMETRY  # gcslam/odometry_t
  keyframe: GCSLAM_KEYFRAME  # gcslam/keyframe_t
  gravity: GCSLAM_GRAVITY    # gcslam/gravity_t
  loop: GCSLAM_LOOP          # gcslam/loop_t
  path: GCSLAM_PATH          # gcslam/path_t
  pose: GCSLAM_POSE          # gcslam/pose_t
  octomap: GCSLAM_OCTOMAP    # gcslam/octomap_t
  status: GCSLAM_STATUS      # gcslam/status_t

runtime:
  # Multi-process mode. ttl=0: multicast never leaves the host; recv_buf_size holds a whole
  # HDL-64E cloud (~2.6 MB encoded).
  lcm_url: "udpm://239.255.76.67:7667?ttl=0&recv_buf_size=8388608"
  log_level: info
  status_period_s: 1.0       # [s]
  max_input_gap_s: 0.5       # [s] a larger step between two samples of one sensor is a gap

# LiDAR-inertial odometry (modules/odometry/README.md lists every key). KITTI's synced OXTS is
# 10 Hz: the IMU gives the initial attitude only, prediction and de-skewing use the
# constant-velocity model. The car moves ~1.2 m per scan: a keyframe every 2 m.
odometry:
  keyframe_distance_m: 2.0
  scan_plane_voxel_m: 0.6
  features:
    # No features on silhouettes either (trunks, poles: docs/DECISIONS.md 28), range steps
    # above 0.5 m. Drive 0013: ATE 0.315 m, end-point 0.63 % (LOAM's choice: 0.347 m, 0.47 %).
    reject_silhouettes: true
    occlusion_jump_m: 0.5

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
