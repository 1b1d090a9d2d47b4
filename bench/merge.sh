#!/usr/bin/env bash
# Sessions joined into one map (issue 26): `gcslam merge` and `--map-mode extend`, measured on a
# simulated scenario. A maps the first part of the route (world seed 1, sensor seed 1); B, a day
# later with other sensor noise, starts inside A's part and drives on beyond it, mapped on its
# own; C = gcslam merge A B. D, two days later, starts inside B's new part (and on the park
# drives beyond it; the urban route ends first) with --map C --map-mode extend (D/extended:
# three sessions). Prints for each folder the map
# against the true world (gcslam eval-map: map.pcd's distance to the true surface, median and
# p95; map.bt's voxels within one voxel of a surface) and the trajectories' ATE: each session
# alone (its own SE(3) fit), and the merged ones in A's frame with no fit of their own, over
# each session's part. Then the merges' wall time and joint-solve figures.
# Usage: bench/merge.sh park|urban [OUT_DIR] [BUILD_DIR (build)]
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
scenario=$1
out=${2:-/tmp/gcslam_merge_$scenario}
bin=${3:-$here/build}/bin
config=$here/configs/sim_$scenario.yaml
case $scenario in
  park) a="duration=600"; b="seed=2&start=300&duration=600&day=1"; d="seed=3&start=700&duration=400&day=2" ;;
  urban) a="duration=70"; b="seed=2&start=35&day=1"; d="seed=3&start=60&day=2" ;;  # the route is 116 s
  *) echo "scenario must be park or urban" >&2; exit 1 ;;
esac
mkdir -p "$out"
step() {  # name command...
  local name=$1 t0
  shift
  t0=$(date +%s.%N)
  if [ ! -f "$out/$name.done" ]; then
    "$@" > "$out/$name.log" 2>&1 || { echo "$name failed: see $out/$name.log" >&2; exit 1; }
    python3 -c "print(round($(date +%s.%N) - $t0, 1))" > "$out/$name.done"
  fi
  echo "$name: $(cat "$out/$name.done") s"
}
run() { "$bin/gcslam" run --no-progress --no-checkpoint --config "$config" "$@"; }
step a run --input "sim:$scenario?world_seed=1&$a" --out "$out/a"
step b run --input "sim:$scenario?world_seed=1&$b" --out "$out/b"
step merge "$bin/gcslam" merge --no-progress "$out/a" "$out/b" -o "$out/c"
step d run --input "sim:$scenario?world_seed=1&$d" --out "$out/d" --map "$out/c" --map-mode extend

python3 - "$out" "$bin/gcslam" "$scenario" "$a" "$b" "$d" <<'PY'
import json, os, subprocess, sys
out, gcslam, sc, a, b, d = sys.argv[1:]
def sh(*args):
    r = subprocess.run(args, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(" ".join(args) + " failed:\n" + r.stdout + r.stderr)
    return r.stdout
def map_eval(folder, world):
    j = os.path.join(out, os.path.basename(folder.rstrip("/")) + "_map.json")
    sh(gcslam, "eval-map", "--world", world, "--map", folder, "--json", j)
    m = json.load(open(j))
    return m
def ate(gt, est, frame_of=None):
    j = est + ".json"
    args = [gcslam, "eval", "--gt", gt, "--est", est, "--json", j]
    if frame_of: args += ["--in-frame-of", frame_of]
    sh(*args)
    return json.load(open(j))["ate"]["rmse"]
def part(folder, first, last, name):
    """The poses of folder's trajectory.tum within [first, last] us, and its gt.tum's."""
    files = []
    for f in ("trajectory.tum", "gt.tum"):
        p = os.path.join(out, name + "_" + f)
        with open(os.path.join(folder, f)) as src, open(p, "w") as dst:
            for line in src:
                if line.startswith("#") or not line.strip(): continue
                t = float(line.split()[0]) * 1e6
                if first - 1 <= t <= last + 1: dst.write(line)
        files.append(p)
    return files
w = lambda q: "sim:%s?world_seed=1&%s" % (sc, q)
rows = []
for name, folder, world in [("A", "a", w(a)), ("B", "b", w(b)), ("C = merge A B", "c", w(a)),
                            ("D (extend, alone)", "d", w(d)), ("D/extended = A B D", "d/extended", w(a))]:
    f = os.path.join(out, folder)
    m = map_eval(f, world)
    n = sum(1 for l in open(os.path.join(f, "trajectory.tum")) if l.strip() and not l.startswith("#"))
    rows.append((name, n, m))
print("\n| folder | keyframes | map.pcd points | to the true surface, median / p95 [m] | map.bt voxels | within one voxel |")
print("|---|---|---|---|---|---|")
for name, n, m in rows:
    pd, ot = m["point_map"]["distance"], m["octomap"]
    print("| %s | %d | %d | %.4f / %.4f | %d | %.1f %% |" % (name, n, pd["count"], pd["median_m"], pd["p95_m"],
                                                           ot["occupied_voxels"], 100 * ot["within_one_voxel"]))
print("\nATE [m]")
A = os.path.join(out, "a")
print("  A alone (its own fit):", round(ate(os.path.join(A, "gt.tum"), os.path.join(A, "trajectory.tum")), 4))
B = os.path.join(out, "b")
print("  B alone (its own fit):", round(ate(os.path.join(B, "gt.tum"), os.path.join(B, "trajectory.tum")), 4))
print("  A in A's frame (its own fit, the reference):", round(ate(os.path.join(A, "gt.tum"), os.path.join(A, "trajectory.tum"), A), 4))
for folder in ("c", "d/extended"):
    f = os.path.join(out, folder)
    st = json.load(open(os.path.join(f, "status.json")))["merge"]
    print("  %s, all %d keyframes in A's frame: %.4f" % (folder, st["keyframes"]["total"],
          ate(os.path.join(f, "gt.tum"), os.path.join(f, "trajectory.tum"), A)))
    for i, s in enumerate(st["sessions"]):
        est, gt = part(f, s["first_utime"], s["last_utime"], folder.replace("/", "_") + "_s%d" % i)
        print("    session %d (%s, %d keyframes): %.4f" % (i + 1, os.path.relpath(s["run"], out), s["keyframes"], ate(gt, est, A)))
    print("    merge: placed after %.1f m, %d matches of %d attempts, residual median %.3f -> %.3f m, A moved %.3f m at most, B %.3f m, %.1f s" % (
        st["placed_after_m"], st["matches"], st["attempts"], st["solve"]["match_residual_median_before_m"],
        st["solve"]["match_residual_median_after_m"], st["solve"]["a_moved_max_m"], st["solve"]["b_moved_max_m"], st["ms"] / 1000))
PY
