#!/usr/bin/env bash
# Memory of localising in a saved map against mapping (issue 26): the same simulated park
# session (world seed 1, sensor seed SEED, the whole 3.1 km route) run twice with gcslam run,
# once with --map MAP (MAP: a finished run of the whole park, made first if missing) and once
# without, each process's RSS sampled every 5 s; prints the figures and plots both against the
# share of the route processed into OUT/localise_rss.png.
# Usage: bench/session_memory.sh [OUT (/tmp/gcslam_session_memory)] [SEED (32)] [BUILD_DIR (build)]
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
out=${1:-/tmp/gcslam_session_memory}
seed=${2:-32}
bin=${3:-$here/build}/bin
config=$here/configs/sim_park.yaml
mkdir -p "$out"
sampled() {  # NAME CMD...: runs CMD, samples its RSS into OUT/NAME.rss ("elapsed_s rss_mib")
  local name=$1; shift
  "$@" > "$out/$name.log" 2>&1 &
  local pid=$! t0
  t0=$(date +%s)
  echo "elapsed_s rss_mib" > "$out/$name.rss"
  while kill -0 $pid 2>/dev/null; do
    local rss
    rss=$(awk '/VmRSS/ {print $2}' /proc/$pid/status 2>/dev/null || true)
    [ -n "$rss" ] && echo "$(( $(date +%s) - t0 )) $(( rss / 1024 ))" >> "$out/$name.rss"
    sleep 5
  done
  wait $pid
}
[ -f "$out/map/status.json" ] || "$bin/gcslam" run --no-progress --no-checkpoint --config "$config" --input sim:park \
  --out "$out/map" > "$out/map.log" 2>&1
input="sim:park?world_seed=1&seed=$seed"
rm -rf "$out/localise" "$out/mapping"
sampled localise "$bin/gcslam" run --no-progress --no-checkpoint --config "$config" --input "$input" --map "$out/map" \
  --out "$out/localise"
sampled mapping "$bin/gcslam" run --no-progress --no-checkpoint --config "$config" --input "$input" --out "$out/mapping"
python3 - "$out" <<'PY'
import json, sys
out = sys.argv[1]
for name in ("localise", "mapping"):
    rows = [list(map(float, l.split())) for l in open(f"{out}/{name}.rss").readlines()[1:]]
    end = rows[-1][0]
    at = lambda share: min(rows, key=lambda r: abs(r[0] - share * end))[1]
    r = json.load(open(f"{out}/{name}/resources.json"))
    print(f"{name}: RSS at 10 % of the route {at(0.1):.0f} MiB, 50 % {at(0.5):.0f}, 90 % {at(0.9):.0f}, "
          f"end {rows[-1][1]:.0f}; peak {r['peak_rss_mib']:.0f} MiB, mean {r['mean_rss_mib']:.0f}; wall {r['wall_s']:.0f} s")
PY
lt=$(tail -1 "$out/localise.rss" | cut -d' ' -f1); mt=$(tail -1 "$out/mapping.rss" | cut -d' ' -f1)
gnuplot <<GP
set terminal pngcairo size 900,500
set output '$out/localise_rss.png'
set title 'gcslam run on the whole simulated park (3.1 km, 30 min of data): process RSS'
set xlabel 'share of the route processed [%] (wall time over the run''s wall time)'
set ylabel 'RSS [MiB]'
set key top left
set grid
plot '$out/localise.rss' every ::1 using (100*\$1/$lt):2 with lines lw 2 title 'localising in the saved park (--map)', \
     '$out/mapping.rss' every ::1 using (100*\$1/$mt):2 with lines lw 2 title 'mapping it (no --map)'
GP
echo "plot: $out/localise_rss.png"
