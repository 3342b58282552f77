#!/usr/bin/env bash
# make demo, part 2: one networked take of the simulated swimmer. A swimcap-server and
# three capture nodes (swimcap-client session), each in its own network namespace on one
# bridge when run as root (TESTING.md "Several hosts on one machine"), else on loopback
# ports of this host (said plainly); each node has two full-size pool6 cameras (720x576 PAL,
# bottom field first; the bottom cameras as PAL DV) and a node clock with an injected offset
# and drift. The world epoch is placed just before the take, so the swimmer crosses the
# capture volume during it; frames are pre-rendered first, two cameras at a time.
#
#   demo_session.sh BUILD_DIR OUT_DIR [--seconds 4] [--cache DIR]
#
# Writes OUT_DIR/nodes/net/001_demo/<node>/ (the take), OUT_DIR/truth/<node>/ (sim ground
# truth), OUT_DIR/server/ (session manifest), OUT_DIR/analysis.json (tests/net/analyze_take.py:
# clock offset errors, start skew, drops), and prints "take folder: ..." at the end. Only
# the namespaces, links and processes it made are removed or signalled (by PID), on any exit.
set -euo pipefail
build=$(cd "$1" && pwd); out=$2; shift 2
seconds=4; cache=
while [ $# -gt 0 ]; do
  case "$1" in
    --seconds) seconds=$2; shift 2 ;;
    --cache) cache=$2; shift 2 ;;
    *) echo "demo_session.sh: unknown option $1" >&2; exit 2 ;;
  esac
done
here=$(cd "$(dirname "$0")" && pwd)
repo=$(cd "$here/../.." && pwd)
server=$build/server/swimcap-server; ctl_exe=$build/server/swimcapctl; client=$build/client/swimcap-client
for exe in "$server" "$ctl_exe" "$client"; do [ -x "$exe" ] || { echo "demo_session.sh: $exe not built" >&2; exit 1; }; done
mkdir -p "$out"; out=$(cd "$out" && pwd)
cache=${cache:-$out/sim-cache}; mkdir -p "$cache"; cache=$(cd "$cache" && pwd)
rig=$repo/deploy/rigs/pool6.yaml
rm -rf "$out/nodes" "$out/truth" "$out/server" "$out"/*.log
mkdir -p "$out/nodes" "$out/truth" "$out/server"

# id  clock offset (ms)  drift (ppm)  camera:phase_ms  camera:phase_ms
nodes=("n1 -37 40 lat-1:0 lat-2:13.7" "n2 12 -80 lat-3:7.1 lat-4:31.3" "n3 250 65 bottom-1:19.9 bottom-2:3.3")
# The take starts at scene time $take_scene s (step 3 schedules it there), and the crawl runs
# $motion_offset_ns ns behind scene time, so at the take's start the pelvis is 1.1 m behind
# the pool6 volume's centre: swimming 0.25 m/s, the stroking arm stays inside the volume
# for the whole take (its reach leaves the far end only in its last frames). Without the
# offset half a 4 s take had the arm past the end of the volume, where no camera measures.
take_scene=3.5
motion_offset_ns=$(python3 -c "print(round((-1.1 + 0.75) / 0.25 * 1e9 - $take_scene * 1e9))")
frames=$(python3 -c "print(int(($seconds + $take_scene + 2.5) * 25))")   # epoch .. T1 with a margin

run=$(( $$ % 1000 )); p=scd${run}
pids=(); namespaces=(); links=()
cleanup() {
  local rc=$?
  for pid in "${pids[@]}"; do kill -TERM "$pid" 2>/dev/null || true; done
  sleep 0.3
  for pid in "${pids[@]}"; do kill -KILL "$pid" 2>/dev/null || true; wait "$pid" 2>/dev/null || true; done
  for ns in "${namespaces[@]}"; do ip netns del "$ns" 2>/dev/null || true; done
  for l in "${links[@]}"; do ip link del "$l" 2>/dev/null || true; done
  exit "$rc"
}
trap cleanup EXIT
netns=0
if [ "$(id -u)" -eq 0 ] && ip netns add "${p}probe" 2>/dev/null; then ip netns del "${p}probe"; netns=1; fi
key=hex:$(od -An -tx1 -N32 /dev/urandom | tr -d ' \n')
od -An -tx1 -N16 /dev/urandom | tr -d ' \n' >"$out/token"
if [ "$netns" = 1 ]; then
  subnet=10.252.$(( run % 250 ))
  ip link add "${p}br" type bridge; links+=("${p}br"); ip link set "${p}br" up
  add_host() {  # name index host
    local ns=${p}$1 v=${p}v$2
    ip netns add "$ns"; namespaces+=("$ns")
    ip link add "$v" type veth peer name "${v}p"; links+=("${v}p")
    ip link set "${v}p" master "${p}br"; ip link set "${v}p" up
    ip link set "$v" netns "$ns"
    ip -n "$ns" addr add "$subnet.$3/24" brd + dev "$v"; ip -n "$ns" link set "$v" up; ip -n "$ns" link set lo up
  }
  add_host srv 0 1
  for i in 1 2 3; do add_host n$i $i $((10 + i)); done
  server_addr=$subnet.1; triggers=(--trigger-target "$subnet.255:7702")
  node_port=7700; clock_port=7701; ctl_port=7703
  trigger_port() { echo 7702; }
  in_ns() { local ns=${p}$1; shift; ip netns exec "$ns" "$@"; }
  exec_in_ns() { local ns=${p}$1; shift; exec ip netns exec "$ns" "$@"; }
  echo "demo session: network namespaces ${p}srv, ${p}n1..n3 on $subnet.0/24 (one bridge; UDP broadcast triggers)"
else
  base=$(( 21000 + run * 10 ))
  server_addr=127.0.0.1; triggers=()
  for i in 1 2 3; do triggers+=(--trigger-target "127.0.0.1:$((base + i))"); done
  node_port=$((base + 5)); clock_port=$((base + 6)); ctl_port=$((base + 7))
  trigger_port() { echo $((base + $1)); }
  in_ns() { shift; "$@"; }
  exec_in_ns() { shift; exec "$@"; }
  echo "demo session: NOTE no network namespaces (not root): server and nodes run on loopback ports of this host"
fi
ctl() { in_ns srv "$ctl_exe" --port "$ctl_port" --token-file "$out/token" "$@"; }

camera_block() {  # name phase_ms epoch truth_dir
  local fmt=yuv420p
  case "$1" in bottom-*) fmt=dv ;; esac
  cat <<TOML
[[cameras]]
name = "$1"
backend = "sim"
device = "$1"
pixel_format = "$fmt"
width = 720
height = 576
fps = 25
field_order = "bottom-first"
[cameras.options]
rig = "$rig"
motion = "crawl"
motion_offset_ns = "$motion_offset_ns"
phase_ns = "$(python3 -c "print(round($2 * 1e6))")"
cache_dir = "$cache"
prerender_frames = "$frames"
TOML
  if [ "$3" != 0 ]; then printf 'epoch_ns = "%s"\nground_truth_dir = "%s"\n' "$3" "$4"; fi
}

# 1. Pre-render every camera into the cache (the key has no epoch), two at a time.
echo "pre-rendering 6 cameras x $frames frames into $cache (reused by later runs) ..."
batch=()
for spec in "${nodes[@]}"; do
  read -r id _ _ c0 c1 <<<"$spec"
  for cam in "$c0" "$c1"; do
    name=${cam%%:*}
    { printf '[node]\nname = "prerender"\noutput_root = "%s/prerender"\nreserve_mib = 16\n[recording]\ncodec = "rawvideo"\n' "$out"
      camera_block "$name" "${cam#*:}" 0 ""; } >"$out/prerender-$name.toml"
    "$client" record --config "$out/prerender-$name.toml" --take "p-$name" --seconds 0.05 >"$out/prerender-$name.log" 2>&1 &
    batch+=($!)
    if [ ${#batch[@]} = 2 ]; then wait "${batch[@]}" || { echo "pre-render failed (see $out/prerender-*.log)" >&2; exit 1; }; batch=(); fi
  done
done
[ ${#batch[@]} = 0 ] || wait "${batch[@]}"
rm -rf "$out/prerender" "$out"/prerender-*.toml

# 2. Server and nodes; the world epoch 6 s ahead (nodes start and sync their clocks for
#    4.5 s; the take is scheduled at scene time $take_scene s in step 3).
epoch=$(python3 -c 'import time; print(time.clock_gettime_ns(time.CLOCK_MONOTONIC) + 6_000_000_000)')
# `exec`: the background job is the server itself, so cleanup's kill reaches it (a
# function run in the background is a subshell, and its child outlived the demo).
(exec_in_ns srv "$server" --session net --node-output-root "$out/nodes" --log-dir "$out/server" --bind "$server_addr" \
  --node-port "$node_port" --clock-port "$clock_port" --control-port "$ctl_port" "${triggers[@]}" --key "$key" \
  --token-file "$out/token" --stop-ack-timeout-ms 4000 >>"$out/server.log" 2>&1) &
pids+=($!)
for _ in $(seq 50); do ctl status >/dev/null 2>&1 && break; sleep 0.1; done
i=0
for spec in "${nodes[@]}"; do
  i=$((i + 1))
  read -r id off drift c0 c1 <<<"$spec"
  { cat <<TOML
[node]
name = "$id"
output_root = "$out/nodes"
reserve_mib = 16
[recording]
codec = "rawvideo"
sync_interval = "500ms"
[session]
server = "$server_addr"
server_port = $node_port
clock_port = $clock_port
trigger_port = $(trigger_port "$i")
key = "$key"
orphan_timeout = "3s"
clock_offset = "${off}ms"
clock_drift_ppm = $drift
truth_dir = "$out/truth"
TOML
    for cam in "$c0" "$c1"; do camera_block "${cam%%:*}" "${cam#*:}" "$epoch" "$out/truth/$id"; done
  } >"$out/$id.toml"
  if [ "$netns" = 1 ]; then
    ip netns exec "${p}n$i" "$client" session --config "$out/$id.toml" >>"$out/$id.log" 2>&1 &
  else
    "$client" session --config "$out/$id.toml" >>"$out/$id.log" 2>&1 &
  fi
  pids+=($!)
done
synced=0
for _ in $(seq 200); do
  synced=$(ctl status --json 2>/dev/null | python3 -c 'import json,sys; print(sum(1 for n in json.load(sys.stdin)["nodes"] if n.get("connected") and n.get("clock_synced")))' || echo 0)
  [ "$synced" -ge 3 ] && break
  sleep 0.1
done
[ "$synced" -ge 3 ] || { echo "demo session: only $synced of 3 nodes synced (logs in $out)" >&2; exit 1; }
sleep 4.5   # > 4 s of clock-sync samples: drift is fitted

# 3. One scheduled take, at scene time $take_scene s (at least 250 ms ahead: a slow clock
#    sync starts it later, and the swimmer is that much further along).
lead_ms=$(python3 -c "import time; print(max(250, round(($epoch + $take_scene * 1e9 - time.clock_gettime_ns(time.CLOCK_MONOTONIC)) / 1e6)))")
start=$(ctl start demo --lead-ms "$lead_ms")
take=$out/nodes/net/$(python3 -c 'import json,sys; d=json.load(sys.stdin); print(d["take"] + "_" + d["name"])' <<<"$start")
sleep "$seconds"
ctl stop >"$out/stop.json"
manifest=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["manifest"])' "$out/stop.json")
python3 "$repo/tests/net/analyze_take.py" --take-dir "$take" --truth-dir "$out/truth" --server-manifest "$manifest" \
  --json "$out/analysis.json"
echo "take folder: $take"
echo "session manifest: $manifest"
