#!/usr/bin/env bash
# Coming back to a saved map (issue 26): relocalisation from unknown starts, measured. Makes a
# prior run of SCENARIO (world seed 1, sensor seed 1, the first PRIOR_S seconds of the route),
# then N sessions with other sensor seeds (101, 102, ...) starting at N points spread over the
# prior's part of the route, and M sessions that start where the prior never was (later on the
# route for the park, another world for the urban), each DURATION seconds with --map PRIOR and
# no initial pose. Prints one row per session and the summary: success rate, wrong placements
# (more than 1 m or 2 deg from the truth anywhere on the session, in the map's frame), distance
# and time until placed (median, worst), the ATE in the map's frame against the map's own.
# The farm is the look-alike case: crop rows 0.75 m apart, driven across in a meander, so its
# later rows (where the off-map sessions start) look like the mapped ones without being them.
# Usage: bench/sessions.sh park|urban|farm [N (20)] [M (5)] [OUT_DIR] [BUILD_DIR (build)]
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
scenario=$1
n=${2:-20}
m=${3:-5}
out=${4:-/tmp/gcslam_sessions_$scenario}
bin=${5:-$here/build}/bin
config=$here/configs/sim_$scenario.yaml
case $scenario in
  park) prior_s=600; duration=60; off_world=1; off_first=900; off_step=100 ;;
  urban) prior_s=110; duration=30; off_world=2; off_first=20; off_step=15 ;;
  farm) prior_s=250; duration=60; off_world=1; off_first=330; off_step=40 ;;
  *) echo "scenario must be park, urban or farm" >&2; exit 1 ;;
esac
mkdir -p "$out"
prior=$out/prior
if [ ! -f "$prior/status.json" ]; then
  echo "prior: sim:$scenario?duration=$prior_s"
  t0=$(date +%s)
  "$bin/gcslam" run --no-progress --no-checkpoint --config "$config" --input "sim:$scenario?duration=$prior_s" \
    --out "$prior" > "$out/prior.log" 2>&1
  echo "  $(( $(date +%s) - t0 )) s"
fi
rows=$out/sessions.csv
echo "kind,start_s,seed,world_seed,relocalised,after_m,after_s,ate_m,ate_max_m,rot_max_deg,map_ate_m,wall_s" > "$rows"
run_one() {  # kind start seed world
  local kind=$1 start=$2 seed=$3 world=$4 dir=$out/$1_$2_$3_$4
  local t0 t1
  t0=$(date +%s.%N)
  "$bin/gcslam" run --no-progress --no-checkpoint --config "$config" --modules odometry,gravity,scancontext,graph \
    --input "sim:$scenario?world_seed=$world&seed=$seed&start=$start&duration=$duration" --out "$dir" --map "$prior" \
    > "$dir.log" 2>&1 || { echo "session $dir failed: see $dir.log" >&2; return; }
  t1=$(date +%s.%N)
  python3 - "$dir" "$kind" "$start" "$seed" "$world" "$t0" "$t1" >> "$rows" <<'PY'
import json, sys
d, kind, start, seed, world, t0, t1 = sys.argv[1:]
s = json.load(open(d + "/status.json"))["session"]
m = json.load(open(d + "/metrics.json")).get("in_map_frame", {})
first = float(open(d + "/gt.tum").readline().split()[0]) * 1e6
after_s = (s["relocalised_at_utime"] - first) / 1e6 if s["relocalised"] else ""
f = lambda k: m.get(k, "")
print(",".join(str(v) for v in [kind, start, seed, world, int(s["relocalised"]), s["relocalised_after_m"] or "",
                                after_s, f("ate_rmse_m"), f("ate_max_m"), f("rot_max_deg"), f("map_ate_rmse_m"),
                                round(float(t1) - float(t0), 1)]))
PY
  tail -1 "$rows"
}
# On the map: starts spread over the prior's route, leaving the last DURATION s inside it.
for i in $(seq 0 $((n - 1))); do
  start=$(python3 -c "print(round(20 + $i * ($prior_s - $duration - 20) / max($n - 1, 1), 1))")
  run_one on "$start" $((101 + i)) 1
done
# Off the map: the park's and the farm's later route (no revisits), the urban's other world.
for i in $(seq 0 $((m - 1))); do
  run_one off $((off_first + i * off_step)) $((201 + i)) "$off_world"
done
python3 - "$rows" <<'PY'
import csv, statistics as st, sys
rows = list(csv.DictReader(open(sys.argv[1])))
on = [r for r in rows if r["kind"] == "on"]; off = [r for r in rows if r["kind"] == "off"]
placed = [r for r in on if r["relocalised"] == "1"]
wrong = [r for r in placed if float(r["ate_max_m"]) > 1.0 or float(r["rot_max_deg"]) > 2.0]
def med_max(k):
    v = [float(r[k]) for r in placed]
    return (st.median(v), max(v)) if v else (float("nan"), float("nan"))
print(f"on the map: {len(placed)} of {len(on)} placed ({100 * len(placed) / max(len(on), 1):.0f} %), wrong {len(wrong)}")
for k, unit in [("after_m", "m"), ("after_s", "s"), ("ate_m", "m"), ("ate_max_m", "m"), ("rot_max_deg", "deg")]:
    a, b = med_max(k)
    print(f"  {k}: median {a:.3f} {unit}, worst {b:.3f} {unit}")
if placed:
    excess = [float(r["ate_m"]) - float(r["map_ate_m"]) for r in placed]
    print(f"  ATE minus the map's own: median {st.median(excess):+.3f} m, worst {max(excess):+.3f} m (map ATE {placed[0]['map_ate_m']} m)")
off_placed = [r for r in off if r["relocalised"] == "1"]
off_wrong = [r for r in off_placed if float(r["ate_max_m"]) > 1.0 or float(r["rot_max_deg"]) > 2.0]
print(f"off the map: {len(off_placed)} of {len(off)} placed (target 0), {len(off_wrong)} of them wrong")
PY
