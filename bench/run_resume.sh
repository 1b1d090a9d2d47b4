#!/usr/bin/env bash
# gcslam run --resume (issue 25, docs/DECISIONS.md 79): the cost of the run's checkpoint and of a
# resume. Runs CONFIG on INPUT three ways into OUT_DIR: without a checkpoint (--no-checkpoint),
# with one (the default, a cut every 2 s of processing), and killed with SIGKILL KILL_AT seconds
# after its first cut then resumed; prints the wall times, the cuts (count, ms each, size), the
# resume's parts (reading the input again to the cut, restoring each module) and whether the
# resumed outputs equal the uninterrupted ones, file by file.
# Usage: bench/run_resume.sh CONFIG INPUT [KILL_AT (default 10)] [BUILD_DIR (default build)] [OUT_DIR]
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
config=$1
input=$2
kill_at=${3:-10}
bin=${4:-$here/build}/bin
out=${5:-$(mktemp -d /tmp/gcslam_run_resume.XXXXXX)}
mkdir -p "$out"
rm -rf "$out/plain" "$out/checkpointed" "$out/killed"
seconds() { date +%s.%N; }
elapsed() { python3 -c "print(f'{$2 - $1:.1f}')"; }

t0=$(seconds)
"$bin/gcslam" run --no-progress --no-checkpoint --config "$config" --input "$input" --out "$out/plain/run" > "$out/plain.log" 2>&1
t1=$(seconds)
"$bin/gcslam" run --no-progress --config "$config" --input "$input" --out "$out/checkpointed/run" > "$out/checkpointed.log" 2>&1
t2=$(seconds)
echo "run without a checkpoint: $(elapsed "$t0" "$t1") s; with one: $(elapsed "$t1" "$t2") s"
grep -h "checkpoint:" "$out/checkpointed.log" | sed 's/^/  /'

# Killed KILL_AT s after its first cut, then resumed.
killed=$out/killed/run
t3=$(seconds)
"$bin/gcslam" run --no-progress --config "$config" --input "$input" --out "$killed" > "$out/killed.1.log" 2>&1 &
pid=$!
while [ ! -f "$killed/checkpoint/run.cut" ]; do sleep 0.05; done
sleep "$kill_at"
cut_bytes=$(stat -c %s "$killed/checkpoint/run.cut")
ck_bytes=$(du -sb "$killed/checkpoint" | cut -f1)
kill -KILL $pid
{ wait $pid; } 2>/dev/null || true
t4=$(seconds)
"$bin/gcslam" run --no-progress --resume "$killed" > "$out/killed.2.log" 2>&1
t5=$(seconds)
echo "killed after $(elapsed "$t3" "$t4") s (run.cut $cut_bytes bytes, the whole checkpoint folder $ck_bytes bytes);"
echo "resumed to the end in $(elapsed "$t4" "$t5") s:"
grep -hE "resuming|resumed|read the input again|checkpoint:" "$out/killed.2.log" | sed 's/^\[info\] /  /'

# The outputs, file by file (what measures the machine left out).
same=0
differ=()
while IFS= read -r f; do
  rel=${f#"$out/checkpointed/run/"}
  case "$rel" in timing.csv|resources.json|*_timing.csv|plots/*) continue ;; esac
  if cmp -s "$f" "$killed/$rel"; then same=$((same + 1)); else differ+=("$rel"); fi
done < <(find "$out/checkpointed/run" -type f | sort)
echo "resumed against uninterrupted: $same files the same; ${#differ[@]} differ: ${differ[*]:-none}"
echo "uninterrupted with a checkpoint against without: $(cmp -s "$out/plain/run/trajectory.tum" "$out/checkpointed/run/trajectory.tum" && echo "trajectory.tum the same" || echo "trajectory.tum DIFFERS")"
echo "(runs in $out)"
