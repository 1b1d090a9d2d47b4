#!/usr/bin/env bash
# SIGTERM to gcslam launch at N moments (issue 25): sim:demo for 14 s at real time inside a
# private network namespace, the launcher stopped T s after its recording starts, for T spread
# over the run; for each, whether every output is readable and consistent with the keyframes
# so far: status.json `complete: false` and `stopped: interrupted`, the final trajectory holding
# every keyframe of the map with ids 0..N-1, pose.tum readable, the checkpoints kept.
# Usage: bench/stop_moments.sh [N (default 10)] [BUILD_DIR (default build)]
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
n=${1:-10}
build=${2:-$here/build}
bin=$build/bin
out=$(mktemp -d /tmp/gcslam_stop.XXXXXX)
echo "bench/stop_moments.sh: $n moments; runs in $out"
echo "| stopped at [s] | exit | complete | stopped | keyframes map / trajectory | ids without a gap | pose.tum poses | checkpoints kept |"
echo "|---|---|---|---|---|---|---|---|"
for i in $(seq 1 "$n"); do
  at=$(python3 -c "print(round(0.5 + ($i - 1) * 12.0 / max(1, $n - 1), 2))")
  name=t$i
  rc=0
  unshare --net bash -c "ip link set lo up && ip route add 224.0.0.0/4 dev lo && \
    ( '$bin/gcslam' launch --config '$here/configs/sim_demo.yaml' --input 'sim:demo?duration=14' --record \
        --run-name $name --logs-dir '$out' > '$out/$name.out' 2>&1 & lp=\$!; \
      until [ -s '$out/$name/run.lcmlog' ]; do sleep 0.05; done; sleep $at; \
      kill -TERM \$(python3 -c \"import json;print(json.load(open('$out/$name/launch.json'))['pid'])\"); wait \$lp )" || rc=$?
  python3 - "$out/$name" "$at" "$rc" <<'PY'
import json, os, sys
run, at, rc = sys.argv[1:4]
st = json.load(open(f"{run}/status.json"))
def rows(p):
    return [l for l in open(p) if l.strip() and not l.startswith("#")] if os.path.exists(p) else []
ids = [int(l.split(",")[0]) for l in rows(f"{run}/keyframes/poses.csv")]
traj = rows(f"{run}/trajectory.tum")
print(f"| {at} | {rc} | {st['complete']} | {st.get('stopped', '')} | {len(ids)} / {len(traj)} | "
      f"{'yes' if ids == list(range(len(ids))) and len(ids) == len(traj) else 'NO'} | {len(rows(f'{run}/pose.tum'))} | "
      f"{'yes' if os.path.exists(f'{run}/checkpoint/session') else 'no'} |")
PY
done
