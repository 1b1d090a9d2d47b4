#!/usr/bin/env bash
# The whole stack live, each module its own process, fed in real time by gcslam-driver-sim
# (VLP-16 at 10 Hz, IMU at 200 Hz, GPS at 5 Hz: the park scenario), inside a private network
# namespace; then bench_live's figures (latency scan -> pose, lost messages, CPU and RSS per
# process). Usage: bench/live_stack.sh [SECONDS (default 600)] [BUILD_DIR (default build)]
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
seconds=${1:-600}
build=${2:-$here/build}
out=$(mktemp -d /tmp/gcslam_live_bench.XXXXXX)
echo "bench/live_stack.sh: ${seconds} s of sim:park in real time; run folder $out/live"
rc=0
unshare --net bash -c "ip link set lo up && ip route add 224.0.0.0/4 dev lo && \
  '$build/bin/gcslam' launch --config '$here/configs/sim_park.yaml' --drivers sim \
    --set 'drivers.sim=sim:park?duration=$seconds' --record --run-name live --logs-dir '$out' --linger 3" || rc=$?
"$build/bin/bench_live" "$out/live"
[ "$rc" -eq 0 ] || echo "bench/live_stack.sh: the launch ended with exit code $rc (see $out/live/*.log)"
exit "$rc"
