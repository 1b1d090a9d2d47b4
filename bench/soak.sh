#!/usr/bin/env bash
# Soak (issue 25): the simulated park live at real time through `gcslam launch --drivers sim`
# (every module its own process, --record), inside a private network namespace, for SECONDS.
# Every 10 s each process's RSS and CPU (from /proc); afterwards the end-to-end latency (a scan's
# arrival at lcm-logger to its GCSLAM_POSE's, one clock) per minute, from the recording. Prints
# a table (RSS of the first and last 10 minutes, its slope per km of route, latency p50/p99 of
# the first and last 10 minutes, messages lost from bench_live) and writes soak_rss.png and
# soak_latency.png beside the samples.
# Usage: bench/soak.sh [SECONDS (default 3600)] [BUILD_DIR (default build)] [OUT_DIR]
# The recording takes about 6 MB/s (VLP-16 scans): 21 GB for the hour; it is deleted at the end
# unless KEEP_LOG=1.
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
seconds=${1:-3600}
build=${2:-$here/build}
out=${3:-$(mktemp -d /tmp/gcslam_soak.XXXXXX)}
mkdir -p "$out"
bin=$build/bin
run=$out/soak
# The park's loop is 3.1 km, about 1820 s at its speeds. A longer soak drives a longer loop in a
# larger park (1400 m x 700 m instead of 1000 m x 500 m, the same density of trees, buildings and
# hills): 7.3 km, the longest loop that fits its 1340 m x 640 m extent, over an hour at its
# speeds (the simulator refuses a longer one, and a duration beyond the route).
longer=()
if (( seconds > 1800 )); then
  route_m=7300
  longer=(--set simulator.world.size_x_m=1400 --set simulator.world.size_y_m=700
          --set simulator.route.extent_x_m=1340 --set simulator.route.extent_y_m=640
          --set simulator.route.length_m=$route_m)
else
  route_m=3100
fi
echo "bench/soak.sh: ${seconds} s of sim:park live (route ${route_m} m); run folder $run"
unshare --net bash -c "ip link set lo up && ip route add 224.0.0.0/4 dev lo && \
  '$bin/gcslam' launch --config '$here/configs/sim_park.yaml' --drivers sim \
    --set 'drivers.sim=sim:park?duration=$seconds' ${longer[*]} --record --run-name soak --logs-dir '$out' --linger 5 \
    > '$out/launch.out' 2>&1; rc=\$?; grep '^Udp' /proc/net/snmp > '$out/udp_counters.txt'; exit \$rc" &
launcher=$!
# Samples every 10 s: seconds since start, process, RSS [MiB], CPU [% of one core] over the
# last 10 s (utime + stime from /proc/PID/stat).
python3 - "$run" "$out/samples.csv" "$launcher" <<'PY'
import json, os, sys, time
run, csv, launcher = sys.argv[1], sys.argv[2], int(sys.argv[3])
tick = os.sysconf("SC_CLK_TCK")
while not os.path.exists(f"{run}/launch.json"):
    time.sleep(0.5)
t0 = time.time()
last = {}
with open(csv, "w") as f:
    f.write("t_s,process,rss_mib,cpu_percent\n")
    while True:
        try:
            os.kill(launcher, 0)
        except ProcessLookupError:
            break
        try:
            procs = json.load(open(f"{run}/launch.json"))["processes"]
        except (ValueError, OSError):
            procs = []
        now = time.time()
        for p in procs:
            try:
                stat = open(f"/proc/{p['pid']}/stat").read().rsplit(")", 1)[1].split()
                rss = [l for l in open(f"/proc/{p['pid']}/status") if l.startswith("VmRSS")][0].split()[1]
            except (OSError, IndexError):
                continue
            cpu_s = (int(stat[11]) + int(stat[12])) / tick
            key = (p["name"], p["pid"])
            if key in last:
                t_prev, c_prev = last[key]
                f.write(f"{now - t0:.1f},{p['name']},{int(rss) / 1024:.1f},{100 * (cpu_s - c_prev) / (now - t_prev):.1f}\n")
            last[key] = (now, cpu_s)
        f.flush()
        time.sleep(10)
PY
wait "$launcher" || echo "bench/soak.sh: the launch ended with exit code $? (see $run/*.log)"
# The namespace's UDP counters: datagrams the kernel dropped because a socket's receive buffer
# was full (RcvbufErrors) are losses below LCM, before any module saw them.
if [ -f "$out/udp_counters.txt" ]; then
  python3 - "$out/udp_counters.txt" <<'PY'
import sys
head, values = [l.split()[1:] for l in open(sys.argv[1])][:2]
c = dict(zip(head, values))
print(f"UDP in the namespace: {c.get('InDatagrams')} datagrams in, {c.get('RcvbufErrors')} dropped for a full "
      f"receive buffer, {c.get('InErrors')} in errors")
PY
fi
"$bin/bench_live" "$run" | tee "$out/bench_live.txt"

# Latency per minute from the recording, the route length, the table and the plots.
python3 - "$run" "$out" <<'PY'
import json, math, os, struct, sys
run, out = sys.argv[1], sys.argv[2]
arrival = {}
lat = []  # (arrival of the pose [s since the first scan], latency [ms])
t_first = None
with open(f"{run}/run.lcmlog", "rb") as f:
    while True:
        head = f.read(28)
        if len(head) < 28: break
        sync, _, ts, clen, dlen = struct.unpack(">IqqII", head)
        if sync != 0xEDA1DA01: break
        ch = f.read(clen).decode()
        if ch in ("GCSLAM_LIDAR", "GCSLAM_POSE"):
            body = f.read(16)
            f.seek(dlen - 16, 1)
            utime = struct.unpack(">q", body[8:16])[0]
            if ch == "GCSLAM_LIDAR":
                arrival[utime] = ts
                if t_first is None: t_first = ts
            elif utime in arrival:
                lat.append(((ts - t_first) / 1e6, (ts - arrival.pop(utime)) / 1e3))
        else:
            f.seek(dlen, 1)

def pct(v, p):
    v = sorted(v)
    return v[min(len(v) - 1, int(p / 100 * (len(v) - 1) + 0.5))] if v else float("nan")

with open(f"{out}/latency.dat", "w") as f:
    minutes = {}
    for t, l in lat: minutes.setdefault(int(t // 60), []).append(l)
    for m in sorted(minutes): f.write(f"{m + 0.5:.1f} {pct(minutes[m], 50):.2f} {pct(minutes[m], 99):.2f}\n")

def tum_length(p):
    pts = [list(map(float, l.split()[1:4])) for l in open(p) if l.strip() and not l.startswith("#")]
    return sum(math.dist(a, b) for a, b in zip(pts, pts[1:]))

km = tum_length(f"{run}/pose.tum") / 1000 if os.path.exists(f"{run}/pose.tum") else float("nan")
rows = [l.strip().split(",") for l in open(f"{out}/samples.csv")][1:]
procs = sorted({r[1] for r in rows})
end = max(float(r[0]) for r in rows) if rows else 0
window = min(600.0, end / 3)
print(f"\nroute {km:.2f} km in {end / 60:.1f} min; windows: the first and last {window / 60:.0f} min\n")
print("| process | RSS first [MiB] | RSS last [MiB] | growth [MiB per km] | CPU mean [%] |")
print("|---|---|---|---|---|")
for p in procs:
    s = [(float(r[0]), float(r[2]), float(r[3])) for r in rows if r[1] == p]
    a = [x[1] for x in s if x[0] <= window]; b = [x[1] for x in s if x[0] >= end - window]
    if not a or not b: continue
    growth = (sum(b) / len(b) - sum(a) / len(a)) / (km * (end - window) / end) if km > 0 else float("nan")
    print(f"| {p} | {sum(a) / len(a):.1f} | {sum(b) / len(b):.1f} | {growth:.1f} | {sum(x[2] for x in s) / len(s):.1f} |")
first = [l for t, l in lat if t <= window]; last = [l for t, l in lat if t >= end - window]
print(f"\nlatency scan -> pose: first {window / 60:.0f} min p50 {pct(first, 50):.1f} ms p99 {pct(first, 99):.1f} ms; "
      f"last {window / 60:.0f} min p50 {pct(last, 50):.1f} ms p99 {pct(last, 99):.1f} ms "
      f"({100 * (pct(last, 99) / pct(first, 99) - 1):+.0f} % at p99); {len(lat)} scans")
with open(f"{out}/rss.gp", "w") as g:
    g.write(f"set terminal pngcairo size 900,500\nset output '{out}/soak_rss.png'\nset datafile separator ','\n"
            "set title 'RSS per process, live sim:park'\nset xlabel 'time [min]'\nset ylabel 'RSS [MiB]'\nset key outside right\n"
            "plot " + ", ".join(f"'< grep \",{p},\" {out}/samples.csv' using ($1/60):3 with lines title '{p}'" for p in procs) + "\n")
with open(f"{out}/latency.gp", "w") as g:
    g.write(f"set terminal pngcairo size 900,500\nset output '{out}/soak_latency.png'\n"
            "set title 'End-to-end latency, scan arrival to GCSLAM\\_POSE, per minute'\nset xlabel 'time [min]'\n"
            f"set ylabel 'latency [ms]'\nplot '{out}/latency.dat' using 1:2 with lines title 'p50', '' using 1:3 with lines title 'p99'\n")
PY
gnuplot "$out/rss.gp" && gnuplot "$out/latency.gp" && echo "plots: $out/soak_rss.png $out/soak_latency.png"
[ "${KEEP_LOG:-0}" = 1 ] || rm -f "$run/run.lcmlog"
