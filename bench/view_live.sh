#!/usr/bin/env bash
# gcslam-view live: the stack's messages of a recorded run (sim:demo, every channel) played by
# lcm-logplayer at 1x in a private network namespace, one headless Chromium page open; then
# bench_view's figures (the server's CPU and memory, the page's memory, frames sent and skipped).
# Usage: bench/view_live.sh [SECONDS (default 59, the whole demo route)] [BUILD_DIR (default build)]
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
seconds=${1:-59}
build=${2:-$here/build}
out=$(mktemp -d /tmp/gcslam_view_bench.XXXXXX)
echo "bench/view_live.sh: recording ${seconds} s of sim:demo with every module into $out/run.lcmlog"
"$build/bin/gcslam" run --config "$here/configs/sim_demo.yaml" --input "sim:demo?duration=$seconds" --out "$out/run" \
  --record "$out/run.lcmlog" > "$out/run.log" 2>&1 || { cat "$out/run.log" >&2; exit 1; }
unshare --net bash -c "ip link set lo up && ip route add 224.0.0.0/4 dev lo && \
  '$build/bin/bench_view' live --log '$out/run.lcmlog' --config '$here/configs/sim_demo.yaml' \
    --lcm-url 'udpm://239.255.76.67:7667?ttl=0&recv_buf_size=8388608'"
rm -rf "$out"
