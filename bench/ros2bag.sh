#!/usr/bin/env bash
# ROS 2 bag reading (issue 29): the simulated urban (HDL-64E) written as an sqlite3 bag, an MCAP
# bag with uncompressed chunks, an MCAP bag with zstd chunks and a ROS 1 bag (the same scans and
# IMU), each read by `bench_ros2bag read` (every event, as `gcslam run --input BAG` reads it: time,
# MB/s, scans/s, peak RSS) and imported by `gcslam import rosbag` (the rawlog written too: wall
# time and peak RSS from /usr/bin/time). Then the same at twice the length: the peak RSS of a
# reader must not grow with the bag.
# Usage: bench/ros2bag.sh [SECONDS (10)] [BUILD_DIR (build)]
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
seconds=${1:-10}
bin=${2:-$here/build}/bin
out=$(mktemp -d /tmp/gcslam_ros2bag.XXXXXX)
trap 'rm -rf "$out"' EXIT
for len in "$seconds" "$((seconds * 2))"; do
  echo "== urban, $len s =="
  "$bin/bench_ros2bag" write "$out/$len" urban "$len"
  for b in sqlite3 mcap mcap_zstd ros1.bag; do
    "$bin/bench_ros2bag" read "$out/$len/$b"
    /usr/bin/time -f "  gcslam import rosbag $b: %e s wall, peak RSS %M KiB" \
      "$bin/gcslam" import rosbag "$out/$len/$b" --lidar /points --imu /imu --no-progress -o "$out/$len/$b.rawlog" > /dev/null
    rm -f "$out/$len/$b.rawlog"
  done
  rm -rf "${out:?}/$len"
done
