# Simulated demo: about 60 s on a 105 m loop in a small park, VLP-16, IMU, RTK, wheel odometry; the default data of scripts/demo and the tests.
# Run: gcslam run --config configs/sim_demo.yaml --input sim:demo --out DIR
# (sim:demo?seed=N&duration=S picks another seed or a shorter run.)

modules: [odometry, gravity, scancontext, graph, mapping]

channels:
  lidar: GCSLAM_LIDAR
  imu: GCSLAM_IMU
  wheel: GCSLAM_WHEEL
  gps: GCSLAM_GPS
  odometry: GCSLAM_ODOMETRY
  keyframe: GCSLAM_KEYFRAME
  gravity: GCSLAM_GRAVITY
  loop: GCSLAM_LOOP
  path: GCSLAM_PATH
  pose: GCSLAM_POSE
  octomap: GCSLAM_OCTOMAP
  status: GCSLAM_STATUS

runtime:
  lcm_url: "udpm://239.255.76.67:7667?ttl=0&recv_buf_size=8388608"
  log_level: info
  status_period_s: 1.0
  max_input_gap_s: 0.5

# The scenario's built-in values (modules/simulator/README.md lists every key, its unit, its
# default and where the default comes from); any key set here overrides them.
simulator:
  scenario: demo
  seed: 1

# LiDAR-inertial odometry with its defaults (modules/odometry/README.md lists every key).
odometry: {}

# Gravity extractor with its defaults (modules/gravity/README.md lists every key).
gravity: {}

# Loop closure (modules/scancontext/README.md lists every key): Scan Context descriptors and
# keyframes near the optimised pose, each candidate verified by registering the two submaps.
# graph.loops switches their use in the graph.
scancontext:
  sensor_height_m: 1.10   # [m] the IMU is 0.8 m up, plus 0.3 m: the ground just above 0

# Pose graph (modules/graph/README.md lists every key): gravity, tilt offset, GPS and loops on.
graph:
  gps_lever_arm: [0, 0, 0.5]   # [m] the simulated antenna, in the body frame

# Maps (modules/mapping/README.md lists every key): keyframe store, map.pcd, map.bt, GCSLAM_OCTOMAP.
mapping:
  sensor_origin_m: [0, 0, 0.3]   # [m] the LiDAR in the body frame (the simulator's default mount)

# Live sensors (modules/drivers/README.md lists every key). `gcslam launch --drivers sim` plays
# this scenario in real time as the stand-in for the real drivers; on the vehicle, list the
# drivers in `start` and give their sources.
drivers:
  start: []
  sim: "sim:demo"
  velodyne:
    model: VLP16
    T_body_lidar: [0, 0, 0.3, 0, 0, 0]   # [m, deg] the simulator's mount
  gps:
    source: ""        # e.g. serial:/dev/ttyUSB0?baud=4800
  imu:
    source: ""        # e.g. serial:/dev/ttyUSB1?baud=921600 (IMU lines) or mrpt
