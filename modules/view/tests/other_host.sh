#!/bin/sh
# ViewBrowserCli.AnotherHostIsRefusedUntilOpened: two "hosts" (network namespaces A and B joined
# by a veth pair). gcslam-view serves a run in A; B tries to open its page over the veth: refused
# with the default bind, answered with --bind 0.0.0.0. Prints one line per attempt.
# Usage: other_host.sh GCSLAM_VIEW RUN_DIR
set -u
view=$1 run=$2
A=gcslam_va_$$ B=gcslam_vb_$$
cleanup() {
  [ -n "${vpid:-}" ] && kill "$vpid" 2>/dev/null
  ip netns del "$A" 2>/dev/null || true
  ip netns del "$B" 2>/dev/null || true
}
trap cleanup EXIT
ip netns add "$A" && ip netns add "$B" || exit 2
ip link add vA netns "$A" type veth peer name vB netns "$B"
ip -n "$A" addr add 10.78.0.1/24 dev vA
ip -n "$B" addr add 10.78.0.2/24 dev vB
for ns in "$A" "$B"; do ip -n "$ns" link set lo up; done
ip -n "$A" link set vA up
ip -n "$B" link set vB up

# Whether `ns` can open http://addr:8765/ (a GET that answers with the page).
get() {
  ip netns exec "$1" timeout 5 bash -c "exec 3<>/dev/tcp/$2/8765 && printf 'GET / HTTP/1.0\r\n\r\n' >&3 && \
    head -c 12 <&3 | grep -q 'HTTP/1.1 200'" 2>/dev/null && echo "$1 -> $2: answered" || echo "$1 -> $2: refused"
}
serve() {
  ip netns exec "$A" "$view" --run "$run" --port 8765 "$@" > /dev/null 2>&1 &
  vpid=$!
  for _ in $(seq 100); do  # until it answers on its own machine (at most 20 s)
    get "$A" 127.0.0.1 | grep -q answered && return
    sleep 0.2
  done
}
stop() {
  kill "$vpid"; wait "$vpid" 2>/dev/null; vpid=
}
serve
echo "default bind:"; get "$A" 127.0.0.1; get "$B" 10.78.0.1
stop
serve --bind 0.0.0.0
echo "--bind 0.0.0.0:"; get "$A" 127.0.0.1; get "$B" 10.78.0.1
stop
