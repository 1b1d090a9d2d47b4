#!/bin/sh
# Two "hosts" on one machine for Live.StackSplitOverTwoHostsReachesTheSameResult: network
# namespaces A and B joined by a veth pair, multicast routed over it (ttl=1 crosses the link,
# ttl=0 would not). A replays the sensors with lcm-logplayer and runs the odometry; B runs
# gravity, scancontext, graph and mapping and records everything. The namespaces are removed
# on exit. Usage: two_hosts.sh GCSLAM CONFIG SENSOR_LOG OUT_DIR
set -eu
gcslam=$1 config=$2 log=$3 out=$4
A=gcslam_a_$$ B=gcslam_b_$$
cleanup() {
  ip netns del "$A" 2>/dev/null || true
  ip netns del "$B" 2>/dev/null || true
}
trap cleanup EXIT
ip netns add "$A"
ip netns add "$B"
ip link add vA netns "$A" type veth peer name vB netns "$B"
ip -n "$A" addr add 10.77.0.1/24 dev vA
ip -n "$B" addr add 10.77.0.2/24 dev vB
for ns in "$A" "$B"; do ip -n "$ns" link set lo up; done
ip -n "$A" link set vA up
ip -n "$B" link set vB up
ip -n "$A" route add 224.0.0.0/4 dev vA
ip -n "$B" route add 224.0.0.0/4 dev vB
url='udpm://239.255.76.67:7667?ttl=1&recv_buf_size=8388608'

# B has no source: it runs until told to stop.
ip netns exec "$B" "$gcslam" launch --config "$config" --modules gravity,scancontext,graph,mapping \
  --record --lcm-url "$url" --run-name b --logs-dir "$out" > "$out/b.out" 2>&1 &
bpid=$!
sleep 2
arc=0
ip netns exec "$A" "$gcslam" launch --config "$config" --modules odometry --replay "$log" --speed 1 \
  --lcm-url "$url" --run-name a --logs-dir "$out" > "$out/a.out" 2>&1 || arc=$?
sleep 3  # B works through what is queued
kill -TERM "$bpid"
brc=0
wait "$bpid" || brc=$?
echo "host A: exit $arc"; tail -n 3 "$out/a.out"
echo "host B: exit $brc"; tail -n 3 "$out/b.out"
[ "$arc" -eq 0 ] && [ "$brc" -eq 0 ]
