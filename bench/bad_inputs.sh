#!/usr/bin/env bash
# The hostile user's battery (docs/BENCHMARKS.md, "Hardening"): about 70 bad inputs of every
# kind (configs, command-line values, rawlogs, LCM logs, KITTI drives), each given to the tools
# as a user would, with what the stack did: its exit code (0 ok, 1 refused or failed, 3
# partial: outputs written from the good part, anything else a crash) and the first line it
# printed about the problem. Prints a markdown table and a count per outcome.
#
#   bench/bad_inputs.sh [BUILD_DIR]   (default build/; real data from GCSLAM_DATA_DIR)
set -uo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
bin=${1:-$here/build}/bin
data=${GCSLAM_DATA_DIR:-$here/../shared/data}
work=$(mktemp -d /tmp/gcslam_bad_inputs.XXXXXX)
trap 'rm -rf "$work"' EXIT
cfg=$here/configs/sim_demo.yaml
declare -A outcomes

# case NAME CMD...: runs CMD, prints a row.
case_() {
  local name=$1
  shift
  local out rc line
  out=$(cd "$work" && "$@" 2>&1)
  rc=$?
  line=$(printf '%s\n' "$out" | grep -m1 -E 'gcslam[-a-z]*: |error|Error|refused|damaged|dropped|outside|must|holds no' | cut -c1-170)
  [ -n "$line" ] || line=$(printf '%s\n' "$out" | tail -1 | cut -c1-170)
  local kind
  case $rc in
    0) kind=ok ;; 1|2|10[0-9]|11[0-9]) kind=refused ;; 3) kind=partial ;; *) kind=CRASH ;;
  esac
  outcomes[$kind]=$(( ${outcomes[$kind]:-0} + 1 ))
  line=${line//|/\\|}
  printf '| %s | %s (%s) | %s |\n' "$name" "$kind" "$rc" "${line//$work\//}"
}
run_cfg() { "$bin/gcslam" run --no-progress --config "$1" --input 'sim:demo?duration=2' --out "$work/out_cfg"; }
# patch FILE OFFSET HEXBYTES: overwrites bytes in place.
patch() { printf "$(printf '%s' "$3" | sed 's/../\\x&/g')" | dd of="$1" bs=1 seek="$2" conv=notrunc status=none; }

echo "| input | outcome (exit code) | what the stack said |"
echo "|---|---|---|"

# --- configs ---------------------------------------------------------------------------------
mk() { cp "$cfg" "$work/$1.yaml"; printf '%b' "$2" >> "$work/$1.yaml"; echo "$work/$1.yaml"; }
case_ "config: a tab in the indentation" run_cfg "$(mk tab 'zz:\n\tkey: 1\n')"
case_ "config: an unclosed brace" run_cfg "$(mk brace 'zz: {a: 1\n')"
case_ "config: an unclosed bracket on the last line" run_cfg "$(mk bracket 'zz: [1, 2\n')"
case_ "config: a duplicate section" run_cfg "$(mk dupsec 'odometry:\n  threads: 1\n')"
printf 'modules: [odometry]\nodometry:\n  threads: 1\n  threads: 2\n' > "$work/dupkey.yaml"
case_ "config: a duplicate key in a section" run_cfg "$work/dupkey.yaml"
: > "$work/empty.yaml"; case_ "config: an empty file" run_cfg "$work/empty.yaml"
printf '# nothing\n\n' > "$work/comment.yaml"; case_ "config: comments only" run_cfg "$work/comment.yaml"
head -c 400 "$bin/gcslam" > "$work/elf.yaml"; case_ "config: a binary (ELF) file" run_cfg "$work/elf.yaml"
printf '\x89PNG\r\n\x1a\nxx' > "$work/png.yaml"; case_ "config: a PNG header" run_cfg "$work/png.yaml"
printf -- '- a\n- b\n' > "$work/list.yaml"; case_ "config: a list at the top" run_cfg "$work/list.yaml"
printf 'hello\n' > "$work/scalar.yaml"; case_ "config: a scalar at the top" run_cfg "$work/scalar.yaml"
printf -- '---\nmodules: []\n---\nmodules: []\n' > "$work/twodocs.yaml"; case_ "config: two YAML documents" run_cfg "$work/twodocs.yaml"
case_ "config: an unknown section" run_cfg "$(mk unknownsec 'odometri:\n  threads: 1\n')"
case_ "config: a directory" run_cfg "$work"
case_ "config: a missing file" "$bin/gcslam" run --config "$work/nope.yaml" --input 'sim:demo?duration=2' --out "$work/o"
for kv in "odometry.keyframe_distance_m=-1" "odometry.scan_plane_voxel_m=0" "odometry.map_plane_voxel_m=-0.5" \
          "odometry.features.sectors=0" "odometry.registration.outer_iterations=1000000000" \
          "odometry.registration.outer_iterations=0" "odometry.registration.solver_iterations=0" \
          "odometry.threads=100000" "odometry.threads=0" "odometry.features.min_range_m=200" \
          "odometry.keyframe_distance_m=nan" "odometry.keyframe_distance_m=1e400" "odometry.threads=two" \
          "runtime.max_record_mb=0" "runtime.max_input_gap_s=-1" "graph.local_iterations=100000000" \
          "graph.window_keyframes=1" "mapping.point_map.voxel_m=0" "mapping.octomap.resolution_m=-1" \
          "scancontext.sectors=0" "scancontext.rings=100000" "gravity.max_window_s=1e9" "odometry.bogus=1"; do
  case_ "config value: $kv" "$bin/gcslam" run --no-progress --config "$cfg" --set "$kv" --input 'sim:demo?duration=2' --out "$work/o_set"
done

# --- command-line values ---------------------------------------------------------------------
for d in 0 -3 nan inf 1e12; do
  case_ "gcslam sim --duration $d" "$bin/gcslam" sim demo --no-progress --duration "$d" -o "$work/d.rawlog"
done
case_ "gcslam sim --seed -1" "$bin/gcslam" sim demo --no-progress --seed -1 -o "$work/d.rawlog"
case_ "input sim:demo?duration=-1" "$bin/gcslam" run --no-progress --config "$cfg" --input 'sim:demo?duration=-1' --out "$work/o"
case_ "input sim:demo?seed=-5" "$bin/gcslam" run --no-progress --config "$cfg" --input 'sim:demo?seed=-5' --out "$work/o"
case_ "input sim:nowhere" "$bin/gcslam" run --no-progress --config "$cfg" --input 'sim:nowhere' --out "$work/o"
for t in "0 0 0 0 0 0 0" "0 0 0 nan 0 0 1" "0 0 0 2 0 0 0" "1 2 3" "1e9 0 0 1 0 0 0"; do
  case_ "--T-body-lidar '$t'" "$bin/gcslam" import rosbag "$work/none.bag" -o "$work/x.rawlog" --lidar /p --imu /i --T-body-lidar "$t"
done
case_ "gcslam run --modules nosuchmodule" "$bin/gcslam" run --no-progress --config "$cfg" --modules nosuchmodule --input 'sim:demo?duration=2' --out "$work/o"
case_ "gcslam-player --speed -1" "$bin/gcslam-player" 'sim:demo?duration=1' --speed -1 --lcm-url memq://

# --- rawlogs ---------------------------------------------------------------------------------
"$bin/gcslam" sim demo --no-progress --duration 8 -o "$work/good.rawlog" > /dev/null 2>&1
size=$(stat -c %s "$work/good.rawlog")
runlog() { "$bin/gcslam" run --no-progress --modules odometry --config "$cfg" --input "$1" --out "$work/out_$(basename "$1")"; }
for pct in 10 50 90; do
  head -c $((size * pct / 100)) "$work/good.rawlog" > "$work/cut$pct.rawlog"
  case_ "rawlog cut at $pct %" runlog "$work/cut$pct.rawlog"
done
head -c $((size - 40)) "$work/good.rawlog" > "$work/cutlast.rawlog"; case_ "rawlog cut 40 bytes short (in its last record)" runlog "$work/cutlast.rawlog"
cp "$work/good.rawlog" "$work/flip.rawlog"; patch "$work/flip.rawlog" $((size / 2)) ff00ff00; case_ "rawlog with 4 bytes overwritten mid-file (gzip data)" runlog "$work/flip.rawlog"
head -c 5000 /dev/urandom > "$work/random.rawlog"; case_ "rawlog of random bytes" runlog "$work/random.rawlog"
: > "$work/empty.rawlog"; case_ "rawlog: an empty file" runlog "$work/empty.rawlog"
printf '\x1f\x8b' > "$work/gzhead.rawlog"; case_ "rawlog: a gzip header only" runlog "$work/gzhead.rawlog"
[ -f "$data/mrpt_common_samples/rot_scan_velodyne.rawlog" ] &&
  case_ "rawlog of a class the stack does not use (MRPT rot_scan sample)" runlog "$data/mrpt_common_samples/rot_scan_velodyne.rawlog"
[ -f "$data/mrpt_common_samples/test_rtk_path.rawlog" ] &&
  case_ "rawlog of GPS only (MRPT RTK sample)" runlog "$data/mrpt_common_samples/test_rtk_path.rawlog"

# --- LCM logs --------------------------------------------------------------------------------
"$bin/gcslam" run --no-progress --modules "" --config "$cfg" --input "$work/good.rawlog" --out "$work/rec" \
  --record "$work/good.lcmlog" --record-channels 'GCSLAM_(LIDAR|IMU|GPS|WHEEL)' > /dev/null 2>&1
lsize=$(stat -c %s "$work/good.lcmlog")
# Offsets of the events (28-byte headers, big-endian lengths at +20 and +24).
offsets=$(off=0; i=0
  while [ $off -lt $lsize ] && [ $i -lt 500 ]; do echo $off
    cl=$(od -An -tu4 --endian=big -j $((off + 20)) -N 4 "$work/good.lcmlog" | tr -d ' ')
    dl=$(od -An -tu4 --endian=big -j $((off + 24)) -N 4 "$work/good.lcmlog" | tr -d ' ')
    off=$((off + 28 + cl + dl)); i=$((i + 1)); done)
e400=$(echo "$offsets" | sed -n 401p)
cp "$work/good.lcmlog" "$work/len.lcmlog"; patch "$work/len.lcmlog" $((e400 + 24)) 7fffffff
case_ "LCM log: event 400's data length 0x7fffffff" runlog "$work/len.lcmlog"
cp "$work/good.lcmlog" "$work/neg.lcmlog"; patch "$work/neg.lcmlog" $((e400 + 24)) ffffff00
case_ "LCM log: a negative data length" runlog "$work/neg.lcmlog"
cp "$work/good.lcmlog" "$work/chan.lcmlog"; patch "$work/chan.lcmlog" $((e400 + 20)) 000003e8
case_ "LCM log: a channel length of 1000" runlog "$work/chan.lcmlog"
cp "$work/good.lcmlog" "$work/sync.lcmlog"; patch "$work/sync.lcmlog" $e400 00
case_ "LCM log: a flipped sync word" runlog "$work/sync.lcmlog"
cl400=$(od -An -tu4 --endian=big -j $((e400 + 20)) -N 4 "$work/good.lcmlog" | tr -d ' ')
cp "$work/good.lcmlog" "$work/hash.lcmlog"; patch "$work/hash.lcmlog" $((e400 + 28 + cl400)) deadbeef
case_ "LCM log: a message's type hash overwritten" runlog "$work/hash.lcmlog"
head -c $((lsize * 6 / 10)) "$work/good.lcmlog" > "$work/cut.lcmlog"; case_ "LCM log cut at 60 %" runlog "$work/cut.lcmlog"
head -c $((e400 + 10)) "$work/good.lcmlog" > "$work/cuthdr.lcmlog"; case_ "LCM log cut inside an event header" runlog "$work/cuthdr.lcmlog"
{ cat "$work/good.lcmlog"; head -c 3000 /dev/urandom; } > "$work/tail.lcmlog"; case_ "LCM log with 3 kB of garbage at the end" runlog "$work/tail.lcmlog"
case_ "gcslam-player on the LCM log with the 0x7fffffff length" "$bin/gcslam-player" "$work/len.lcmlog" --speed 0 --lcm-url memq:// --no-progress

# --- KITTI drives ----------------------------------------------------------------------------
drive=$data/kitti_raw_0013/raw_data/2011_09_26/2011_09_26_drive_0013_sync
if [ -d "$drive" ]; then
  # A copy of the drive's folders with the scans linked, so that one file can be damaged.
  mkdrive() {
    local d=$work/$1/2011_09_26_drive_0013_sync
    mkdir -p "$d/velodyne_points/data" "$d/oxts"
    cp "$drive/../calib_imu_to_velo.txt" "$work/$1/"
    cp "$drive"/velodyne_points/*.txt "$d/velodyne_points/"
    cp -r "$drive/oxts/." "$d/oxts/"
    for f in "$drive"/velodyne_points/data/*; do ln -s "$f" "$d/velodyne_points/data/"; done
    echo "$d"
  }
  runk() { "$bin/gcslam" run --no-progress --modules odometry --config "$here/configs/kitti.yaml" --input "$1" --out "$work/out_k"; }
  d=$(mkdrive k1); rm "$d/velodyne_points/data/0000000050.bin.xz"; head -c 15 /dev/zero > "$d/velodyne_points/data/0000000050.bin"
  case_ "KITTI: scan 50 a 15-byte file" runk "$d"
  d=$(mkdrive k2); rm "$d/velodyne_points/data/0000000060.bin.xz"; xz -dc "$drive/velodyne_points/data/0000000060.bin.xz" > "$d/velodyne_points/data/0000000060.bin"
  patch "$d/velodyne_points/data/0000000060.bin" 160 0000c07f0000c07f; case_ "KITTI: NaN points inside scan 60" runk "$d"
  d=$(mkdrive k3); sed -i '1s/.*/nan nan 116 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 1 1 4 8 4 4/' "$d/oxts/data/0000000010.txt"
  case_ "KITTI: an OXTS record of NaN" runk "$d"
  d=$(mkdrive k4); sed -i '1s/^[^ ]* /90.0 /' "$d/oxts/data/0000000020.txt"; case_ "KITTI: an OXTS latitude of 90 deg" runk "$d"
  d=$(mkdrive k5); sed -i 's/^R: .*/R: 0 0 0 0 0 0 0 0 0/' "$work/k5/calib_imu_to_velo.txt"; case_ "KITTI: a calibration R of zeros" runk "$d"
  d=$(mkdrive k6); sed -i '30s/^2011/31011/' "$d/velodyne_points/timestamps.txt"; case_ "KITTI: a scan stamped 29,000 years ahead" runk "$d"
  d=$(mkdrive k7); rm "$d/velodyne_points/timestamps_start.txt" "$d/velodyne_points/timestamps.txt"; case_ "KITTI: timestamps missing" runk "$d"
  d=$(mkdrive k8); rm "$d"/velodyne_points/data/*; case_ "KITTI: no scans" runk "$d"
fi

echo
for k in "${!outcomes[@]}"; do echo "- $k: ${outcomes[$k]}"; done
