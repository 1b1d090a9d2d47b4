#!/usr/bin/env bash
# gcslam launch under SIGKILL (issue 25): the simulated demo (sim:demo, 60 s, 105 m loop) played
# in real time through `gcslam launch --input` inside a private network namespace, once
# uninterrupted and once per stateful module killed with SIGKILL KILL_AT seconds after the
# launch started. Per fault: keyframes in the final trajectory and in the map and whether their
# ids have a gap (a lost keyframe), ATE against the truth and against the uninterrupted run,
# height error at the end, time from the kill to the module's first output after its restart
# (on its data channel after its first status, or for mapping and scancontext that status), the
# resume time, and the
# checkpoint's size and time per keyframe (writer thread, and the module's own thread).
# Usage: bench/faults.sh [KILL_AT (default 30)] [BUILD_DIR (default build)] [MODULES...]
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
kill_at=${1:-30}
build=${2:-$here/build}
shift $(( $# > 2 ? 2 : $# )) || true
modules=${*:-odometry gravity scancontext graph mapping}
bin=$build/bin
config=$here/configs/sim_demo.yaml
out=$(mktemp -d /tmp/gcslam_faults.XXXXXX)
echo "bench/faults.sh: sim:demo in real time, SIGKILL ${kill_at} s in; runs in $out"
"$bin/gcslam" run --no-progress --config "$config" --input sim:demo --out "$out/offline" > "$out/offline.log" 2>&1

one() {  # one NAME MODULE: a launch, MODULE (or none) killed kill_at s in
  local name=$1 mod=$2
  unshare --net bash -c "ip link set lo up && ip route add 224.0.0.0/4 dev lo && \
    ( '$bin/gcslam' launch --config '$config' --input sim:demo --record --run-name $name --logs-dir '$out' \
        > '$out/$name.out' 2>&1 & lp=\$!; \
      if [ $mod != none ]; then sleep $kill_at; \
        pid=\$(python3 -c \"import json;print([p['pid'] for p in json.load(open('$out/$name/launch.json'))['processes'] if p['name']=='$mod'][0])\"); \
        python3 -c 'import time;print(int(time.time()*1e6))' > '$out/$name.killed'; kill -9 \$pid; fi; \
      wait \$lp )" || echo "launch $name ended with exit code $?"
  "$bin/gcslam" eval --gt "$out/offline/gt.tum" --est "$out/$name/trajectory.tum" --json "$out/$name.truth.json" > /dev/null
  if [ "$name" != base ]; then
    "$bin/gcslam" eval --gt "$out/base/trajectory.tum" --est "$out/$name/trajectory.tum" --json "$out/$name.base.json" > /dev/null
  fi
}

one base none
for m in $modules; do one "kill_$m" "$m"; done

python3 - "$out" $modules <<'PY'
import json, struct, sys
out, modules = sys.argv[1], sys.argv[2:]
channel = {"odometry": "GCSLAM_ODOMETRY", "gravity": "GCSLAM_GRAVITY", "graph": "GCSLAM_PATH"}

def events(path):
    with open(path, "rb") as f:
        data = f.read()
    i = 0
    while i + 28 <= len(data):
        sync, _, utime, clen, dlen = struct.unpack(">IqqII", data[i:i + 28])
        if sync != 0xEDA1DA01: break
        ch = data[i + 28:i + 28 + clen].decode()
        payload = data[i + 28 + clen:i + 28 + clen + dlen]
        yield utime, ch, payload
        i += 28 + clen + dlen

def status_module(p):
    n = struct.unpack(">I", p[16:20])[0]
    return p[20:20 + n - 1].decode(errors="replace")

def ids(run):
    with open(f"{out}/{run}/keyframes/poses.csv") as f:
        return [int(l.split(",")[0]) for l in f if l.strip() and not l.startswith("#")]

def tum(run):
    with open(f"{out}/{run}/trajectory.tum") as f:
        return sum(1 for l in f if l.strip() and not l.startswith("#"))

def z_end(j):
    return j["z"]["start_end_height_m"] - j["z"]["gt_start_end_height_m"]

base_truth = json.load(open(f"{out}/base.truth.json"))
base_st = json.load(open(f"{out}/base/status.json"))
print(f"\nuninterrupted: {tum('base')} keyframes in the trajectory, {len(ids('base'))} in the map, "
      f"ATE {base_truth['ate']['rmse']:.4f} m, height at the end {z_end(base_truth):+.3f} m\n")
print("| killed | keyframes trajectory / map | ids without a gap | ATE vs truth [m] | ATE vs uninterrupted [m] | height at the end [m] | kill to first output [s] | resume [ms] |")
print("|---|---|---|---|---|---|---|---|")
for m in modules:
    run = f"kill_{m}"
    t = json.load(open(f"{out}/{run}.truth.json")); b = json.load(open(f"{out}/{run}.base.json"))
    st = json.load(open(f"{out}/{run}/status.json"))
    k = ids(run)
    killed = int(open(f"{out}/{run}.killed").read())
    # The restarted process's first status (said right after its resume), then, for a module
    # with a data channel, its first message there (one published just before the kill and
    # logged just after it is not the restarted module's).
    first = restarted = None
    for utime, ch, p in events(f"{out}/{run}/run.lcmlog"):
        if utime <= killed: continue
        if restarted is None and ch == "GCSLAM_STATUS" and status_module(p) == m:
            restarted = utime
            if m not in channel:
                first = (utime - killed) / 1e6
                break
        elif restarted is not None and m in channel and ch == channel[m]:
            first = (utime - killed) / 1e6
            break
    resume = st["modules"].get(m, {}).get("values", {}).get("resume_ms")
    print(f"| {m} | {tum(run)} / {len(k)} | {'yes' if k == list(range(len(k))) else 'NO'} | {t['ate']['rmse']:.4f} | "
          f"{b['ate']['rmse']:.4f} | {z_end(t):+.3f} | {first if first is None else round(first, 2)} | "
          f"{'-' if resume is None else round(resume)} |")

print("\nCheckpoint per keyframe in the uninterrupted run (status.json, the modules' own figures):\n")
print("| module | writes | MB written | MB per keyframe | writer ms mean / max | own-thread ms per keyframe | handler ms per keyframe | own-thread share |")
print("|---|---|---|---|---|---|---|---|")
kf = tum("base")
for m in ["odometry", "gravity", "scancontext", "graph", "mapping"]:
    s = base_st["modules"].get(m)
    if not s: continue
    v = s.get("values", {})
    lat = s.get("latency_ms", {})
    handler = lat.get("mean", 0) * s["messages_in"] / kf if kf else 0
    own = v.get("checkpoint_thread_ms", 0) / kf if kf else 0
    print(f"| {m} | {v.get('checkpoint_writes', 0):.0f} | {v.get('checkpoint_mb', 0):.2f} | {v.get('checkpoint_mb', 0) / kf:.3f} | "
          f"{v.get('checkpoint_write_ms_mean', 0):.2f} / {v.get('checkpoint_write_ms_max', 0):.2f} | {own:.3f} | {handler:.2f} | "
          f"{100 * own / handler if handler else 0:.1f} % |")
PY
