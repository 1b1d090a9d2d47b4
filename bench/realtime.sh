#!/usr/bin/env bash
# The whole stack against the clock (issue 28), every configured module:
#   gcslam run (one process) on KITTI 0013 from its drive folder and from its imported rawlog, on
#   the simulated urban (HDL-64E) and park (VLP-16) streamed from sim:; bench_realtime reads each
#   run folder: per module and per scan the median, p99 and max, the real-time factor, the CPU
#   time per scan over every thread, the OctoMap's rebuilds and the loop verifications;
#   gcslam launch --input at 1x (every module its own process, on udpm:// inside a private
#   network namespace) on KITTI 0013 and on the simulated urban (its rawlog made first by gcslam
#   sim), recorded; bench_live reads the recording: latency from a scan's arrival to its pose on
#   GCSLAM_POSE, messages published against those recorded and counted in, CPU and RSS per process;
#   overload: the same launch fed faster than the stack can go, at 2x and 4x, on KITTI's imported
#   rawlog and on the simulated urban: what each module skipped, missed and how far behind it
#   fell (bench_live's "behind the input" table), the process's peak memory.
#
#   bench/realtime.sh [--only LIST] [--work DIR] [--build DIR]
#
#   --only LIST  comma-separated: kitti-drive, kitti-rawlog, urban, park, launch-kitti,
#                launch-urban, overload-kitti, overload-urban (default: all; the park alone takes
#                about 8 minutes, all about 25)
#   --work DIR   where the run folders go (default logs/realtime/<date-time>; kept for inspection)
#   --build DIR  the build folder whose binaries run (default build/)
#
# KITTI comes from GCSLAM_DATA_DIR (default ../shared/data beside the checkout); without it the
# KITTI runs are skipped with the path looked in. The figures go to stdout and to WORK/summary.txt.
# Run it on a machine doing nothing else: every figure is a time.
set -uo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
build="$here/build"
work=""
only=""
while [ $# -gt 0 ]; do
  case "$1" in
    --only) only=${2:?--only needs a list}; shift ;;
    --work) work=${2:?--work needs a folder}; shift ;;
    --build) build=${2:?--build needs a folder}; shift ;;
    -h|--help) sed -n '2,21p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "bench/realtime.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
  shift
done
all="kitti-drive,kitti-rawlog,urban,park,launch-kitti,launch-urban,overload-kitti,overload-urban"
for item in ${only//,/ }; do
  case ",$all," in
    *",$item,"*) ;;
    *) echo "bench/realtime.sh: --only: unknown run '$item' ($all)" >&2; exit 2 ;;
  esac
done
wanted() { [ -z "$only" ] || [[ ",$only," == *",$1,"* ]]; }
gcslam="$build/bin/gcslam"
for b in "$gcslam" "$build/bin/bench_realtime" "$build/bin/bench_live"; do
  [ -x "$b" ] || { echo "bench/realtime.sh: $b is not built (cmake --build $build)" >&2; exit 2; }
done
work=${work:-$here/logs/realtime/$(date +%Y%m%d-%H%M%S)}
mkdir -p "$work"
summary="$work/summary.txt"
data=${GCSLAM_DATA_DIR:-$here/../shared/data}
drive="$data/kitti_raw_0013/raw_data/2011_09_26/2011_09_26_drive_0013_sync"
failed=0

{
  echo "bench/realtime.sh on $(hostname), $(nproc) cores, $(git -C "$here" rev-parse --short HEAD 2>/dev/null || echo '?'), $(date -u '+%Y-%m-%d %H:%M UTC')"
  grep -m1 'model name' /proc/cpuinfo | sed 's/.*: /CPU: /'
  echo "load average before: $(cut -d' ' -f1-3 /proc/loadavg)"
  echo
} | tee "$summary"

# offline NAME TARGET_RTF CONFIG INPUT: gcslam run, every module, then its figures.
offline() {
  local name=$1 target=$2 config=$3 input=$4 dir="$work/run/$1"
  rm -rf "$dir"
  echo "-- gcslam run --config $config --input $input --out $dir" | tee -a "$summary"
  if ! "$gcslam" run --config "$here/$config" --input "$input" --out "$dir" --no-progress >"$work/$name.log" 2>&1; then
    echo "gcslam run failed for $name: see $work/$name.log" | tee -a "$summary"
    failed=1
    return
  fi
  "$build/bin/bench_realtime" "$dir" --label "$name" --target-rtf "$target" | tee -a "$summary"
  echo | tee -a "$summary"
}

# live NAME CONFIG INPUT [SPEED]: gcslam launch --input at SPEED (default 1x), recorded, in a
# private network namespace.
live() {
  local name=$1 config=$2 input=$3 speed=${4:-1} logs="$work/launch"
  rm -rf "${logs:?}/$name"
  mkdir -p "$logs"
  echo "-- gcslam launch --config $config --input $input --speed $speed --record (own network namespace)" | tee -a "$summary"
  local ns=(unshare --net)
  [ "$(id -u)" -eq 0 ] || ns=(unshare --user --map-root-user --net)
  if ! "${ns[@]}" bash -c "ip link set lo up && ip route add 224.0.0.0/4 dev lo && \
      '$gcslam' launch --config '$here/$config' --input '$input' --speed $speed --record --run-name '$name' \
        --logs-dir '$logs' --linger 3" >"$work/$name.log" 2>&1; then
    echo "gcslam launch failed for $name: see $work/$name.log and $logs/$name/*.log" | tee -a "$summary"
    failed=1
    return
  fi
  "$build/bin/bench_live" "$logs/$name" | tee -a "$summary"
  echo | tee -a "$summary"
}

kitti_ok=1
if [ ! -d "$drive" ]; then
  kitti_ok=0
  echo "KITTI 0013 not found at $drive (GCSLAM_DATA_DIR): its runs are skipped" | tee -a "$summary"
fi
if [ "$kitti_ok" = 1 ] && wanted kitti-drive; then offline kitti-drive 1.5 configs/kitti.yaml "$drive"; fi
if [ "$kitti_ok" = 1 ] && { wanted kitti-rawlog || wanted overload-kitti; }; then
  "$gcslam" import kitti "$drive" -o "$work/kitti.rawlog" --no-progress >"$work/import.log" 2>&1 ||
    { echo "gcslam import kitti failed: see $work/import.log" | tee -a "$summary"; failed=1; }
  [ -f "$work/kitti.rawlog" ] && wanted kitti-rawlog && offline kitti-rawlog 2 configs/kitti.yaml "$work/kitti.rawlog"
fi
if wanted urban; then offline urban 0 configs/sim_urban.yaml sim:urban; fi
if wanted park; then offline park 8 configs/sim_park.yaml sim:park; fi
if [ "$kitti_ok" = 1 ] && wanted launch-kitti; then live launch-kitti configs/kitti.yaml "$drive"; fi
if [ "$kitti_ok" = 1 ] && wanted overload-kitti && [ -f "$work/kitti.rawlog" ]; then
  # From the rawlog: the drive folder's xz scans take the player a core at 2x already.
  for speed in 2 4; do live "overload-kitti-${speed}x" configs/kitti.yaml "$work/kitti.rawlog" "$speed"; done
fi
if wanted launch-urban || wanted overload-urban; then
  if "$gcslam" sim urban -o "$work/urban.rawlog" >"$work/sim.log" 2>&1; then
    wanted launch-urban && live launch-urban configs/sim_urban.yaml "$work/urban.rawlog"
    if wanted overload-urban; then
      for speed in 2 4; do live "overload-urban-${speed}x" configs/sim_urban.yaml "$work/urban.rawlog" "$speed"; done
    fi
  else
    echo "gcslam sim urban failed: see $work/sim.log" | tee -a "$summary"
    failed=1
  fi
fi
echo "bench/realtime.sh: figures in $summary, run folders in $work" | tee -a "$summary"
exit "$failed"
