#!/usr/bin/env bash
# Networked session test and demo: one swimcap-server and three capture nodes, each in its
# own network namespace on one bridge (TESTING.md "Several hosts on one machine"), each
# node with two rendered sim cameras from its node config (backend "sim", the pool6 scene
# through small 120x96 cameras, one shared world epoch) and an injected node clock
# offset/drift; takes are recorded and checked against the sim's ground truth by
# tests/net/analyze_take.py.
#
#   session_test.sh --mode ci    CTest: clean take (3.5 s) with one node that holds the wrong
#                                trigger key, hostile triggers (forged/replayed/stale), a
#                                take with a node's link down 5 s and a node joining late,
#                                a take whose server is killed (SIGKILL) mid-take.
#   session_test.sh --mode long  the clean take for 10 s, then the same fault takes.
#   session_test.sh --mode demo  one 4 s take, per-node figures (make demo). Without root it
#                                runs on loopback ports instead of namespaces and says so.
#   session_test.sh --mode pool --out DIR [--seconds 4] [--format yuv420p|dv] [--cache DIR]
#                                [--codec rawvideo|ffv1] (rawvideo by default: six FFV1
#                                encoders do not keep up on two shared cores)
#                                one take of 3 nodes x 2 full-size pool6 cameras (720x576,
#                                crawl swimmer, pre-rendered into --cache first) kept in DIR:
#                                DIR/nodes/<session>/<NNN>_<name>/<node>/, DIR/truth/<node>/
#                                (sim ground truth per camera), DIR/server/ (session manifest).
# Exit 77 = skipped (ci/long need root for namespaces). Everything created is torn down on
# exit (trap), only processes this script started are signalled, by PID.
set -euo pipefail

MODE=ci
BUILD=${SWIMCAP_BINARY_DIR:-build/release}
KEEP=${KEEP:-0}
OUT=
POOL_SECS=4
POOL_FORMAT=yuv420p
POOL_CODEC=rawvideo
CACHE=
while [ $# -gt 0 ]; do
  case "$1" in
    --mode) MODE=$2; shift 2 ;;
    --build) BUILD=$2; shift 2 ;;
    --out) OUT=$2; shift 2 ;;
    --seconds) POOL_SECS=$2; shift 2 ;;
    --format) POOL_FORMAT=$2; shift 2 ;;
    --cache) CACHE=$2; shift 2 ;;
    --codec) POOL_CODEC=$2; shift 2 ;;
    *) echo "usage: $0 [--mode ci|long|demo|pool] [--build DIR] [--out DIR --seconds N --format F --cache DIR]" >&2; exit 2 ;;
  esac
done
if [ "$MODE" = pool ] && [ -z "$OUT" ]; then echo "usage: --mode pool needs --out DIR" >&2; exit 2; fi
HERE=$(cd "$(dirname "$0")" && pwd)
BUILD=$(cd "$BUILD" && pwd)
SERVER=$BUILD/server/swimcap-server
CTL=$BUILD/server/swimcapctl
NODE=$BUILD/client/swimcap-client
PROBE=$BUILD/tests/net/swimcap-trigger-probe
for exe in "$SERVER" "$CTL" "$NODE" "$PROBE"; do
  [ -x "$exe" ] || { echo "FAIL: $exe not built" >&2; exit 1; }
done

RUN=$(( $$ % 1000 ))
P=sc5${RUN}
if [ "$MODE" = pool ]; then
  mkdir -p "$OUT"; WORK=$(cd "$OUT" && pwd); KEEP=1
  CACHE=${CACHE:-$WORK/sim-cache}
else
  WORK=$(mktemp -d /tmp/swimcap-net.XXXXXX)
fi
PIDS=()
NAMESPACES=()
LINKS=()
NETNS=0
if [ "${SWIMCAP_NET_LOOPBACK:-0}" != 1 ] && [ "$(id -u)" -eq 0 ] && ip netns add "${P}probe" 2>/dev/null; then
  ip netns del "${P}probe"
  NETNS=1
fi

cleanup() {
  local rc=$?
  for pid in "${PIDS[@]}"; do kill -TERM "$pid" 2>/dev/null || true; done
  sleep 0.3
  for pid in "${PIDS[@]}"; do kill -KILL "$pid" 2>/dev/null || true; wait "$pid" 2>/dev/null || true; done
  for ns in "${NAMESPACES[@]}"; do ip netns del "$ns" 2>/dev/null || true; done
  for l in "${LINKS[@]}"; do ip link del "$l" 2>/dev/null || true; done
  if [ "$rc" -ne 0 ] && [ "$rc" -ne 77 ]; then
    echo "---- logs ($WORK)"; tail -n 15 "$WORK"/*.log 2>/dev/null || true
  fi
  if [ "$KEEP" = 1 ]; then echo "kept $WORK"; else rm -rf "$WORK"; fi
  exit "$rc"
}
trap cleanup EXIT

if [ "$NETNS" = 0 ]; then
  if [ "$MODE" != demo ]; then
    echo "SKIP: net/session needs root to create network namespaces (run as root; CI does)"
    exit 77
  fi
  echo "NOTE: no network namespaces (not root, or SWIMCAP_NET_LOOPBACK=1): server and nodes run on loopback ports of this host."
fi

KEY=hex:$(od -An -tx1 -N32 /dev/urandom | tr -d ' \n')
WRONG_KEY=hex:$(od -An -tx1 -N32 /dev/urandom | tr -d ' \n')
od -An -tx1 -N16 /dev/urandom | tr -d ' \n' > "$WORK/token"
NODES_ROOT=$WORK/nodes
TRUTH=$WORK/truth
mkdir -p "$NODES_ROOT" "$TRUTH" "$WORK/server"
CTLPORT=17703

# Node table: id offset_ms drift_ppm camera:phase_ms camera:phase_ms (cameras of pool6)
NODE_SPECS=(
  "n1 -37 40 lat-1:0 lat-2:13.7"
  "n2 12 -80 lat-3:7.1 lat-4:31.3"
  "n3 250 65 bottom-1:19.9 bottom-2:3.3"
  "n4 -5 25 lat-1:11.0 bottom-1:27.5"
)
# Cameras: the ci/long/demo takes film the pool6 scene through 120x96 cameras (8 rendered
# cameras on 2 shared cores); --mode pool uses the real 720x576 rig, pre-rendered.
if [ "$MODE" = pool ]; then
  RIG=$HERE/../../deploy/rigs/pool6.yaml; CAM_W=720; CAM_H=576; CAM_FMT=$POOL_FORMAT
  CAM_ORDER=bottom-first; EDGES=4; CAM_CODEC=$POOL_CODEC
else
  RIG=$WORK/pool6_small.yaml; CAM_W=120; CAM_H=96; CAM_FMT=gray; CAM_ORDER=progressive; EDGES=1; CAM_CODEC=ffv1
  python3 "$HERE/scale_rig.py" "$HERE/../../deploy/rigs/pool6.yaml" "$RIG" $CAM_W $CAM_H
fi
RIG=$(cd "$(dirname "$RIG")" && pwd)/$(basename "$RIG")

SUBNET=10.251.$(( RUN % 250 ))
if [ "$NETNS" = 1 ]; then
  BR=${P}br
  ip link add "$BR" type bridge; LINKS+=("$BR"); ip link set "$BR" up
  add_host() {  # name index
    local ns=${P}$1 v=${P}v$2
    ip netns add "$ns"; NAMESPACES+=("$ns")
    ip link add "$v" type veth peer name "${v}p"; LINKS+=("${v}p")
    ip link set "${v}p" master "$BR"; ip link set "${v}p" up
    ip link set "$v" netns "$ns"
    ip -n "$ns" addr add "$SUBNET.$3/24" brd + dev "$v"
    ip -n "$ns" link set "$v" up
    ip -n "$ns" link set lo up
  }
  add_host srv 0 1
  for i in 1 2 3 4; do add_host n$i $i $((10 + i)); done
  SERVER_ADDR=$SUBNET.1
  TRIGGERS=(--trigger-target "$SUBNET.255:7702")
  in_ns() { local ns=${P}$1; shift; ip netns exec "$ns" "$@"; }
  NS_EXEC=(ip netns exec)
  node_trigger_port() { echo 7702; }
else
  SERVER_ADDR=127.0.0.1
  BASE=$(( 20000 + RUN * 10 ))
  TRIGGERS=()
  for i in 1 2 3 4; do TRIGGERS+=(--trigger-target "127.0.0.1:$((BASE + i))"); done
  in_ns() { shift; "$@"; }
  NS_EXEC=()
  node_trigger_port() { echo $((BASE + $1)); }
fi
NODE_PORT=7700; CLOCK_PORT=7701
if [ "$NETNS" = 0 ]; then NODE_PORT=$((BASE + 5)); CLOCK_PORT=$((BASE + 6)); CTLPORT=$((BASE + 7)); fi

SERVER_PID=
start_server() {  # the session state in --log-dir carries take numbers and an active take over
  # In namespaces the server listens on 0.0.0.0 (its namespace has one link) so that it
  # also hears the discovery broadcast; on loopback it stays on 127.0.0.1.
  "${NS_EXEC[@]}" ${NS_EXEC:+${P}srv} "$SERVER" --session net --node-output-root "$NODES_ROOT" --log-dir "$WORK/server" \
    --bind "$([ "$NETNS" = 1 ] && echo 0.0.0.0 || echo "$SERVER_ADDR")" --node-port $NODE_PORT --clock-port $CLOCK_PORT --control-port $CTLPORT \
    "${TRIGGERS[@]}" --key "$KEY" --token-file "$WORK/token" --stop-ack-timeout-ms 4000 \
    >>"$WORK/server.log" 2>&1 &
  SERVER_PID=$!; PIDS+=("$SERVER_PID")
  for _ in $(seq 50); do ctl status >/dev/null 2>&1 && return 0; sleep 0.1; done
  echo "FAIL: server did not come up" >&2; return 1
}
ctl() { in_ns srv "$CTL" --port $CTLPORT --token-file "$WORK/token" "$@"; }

PRERENDER=0
EPOCH=0
# n4 (joins late, ci/long) finds the server by a signed broadcast: [session] server = "auto".
node_server() { if [ "$NETNS" = 1 ] && [ "$1" = 4 ]; then echo auto; else echo "$SERVER_ADDR"; fi; }
write_node_config() {  # index -> $WORK/<id>.toml
  local i=$1
  read -r id off drift c0 c1 <<<"${NODE_SPECS[$((i - 1))]}"
  local cfg=$WORK/$id.toml
  cat > "$cfg" <<CFG
[node]
name = "$id"
output_root = "$NODES_ROOT"
reserve_mib = 16
[recording]
codec = "$CAM_CODEC"
ffv1_threads = 1
sync_interval = "500ms"
[session]
server = "$(node_server "$i")"
discovery_broadcast = "$SUBNET.255"
server_port = $NODE_PORT
clock_port = $CLOCK_PORT
trigger_port = $(node_trigger_port "$i")
key = "$KEY"
orphan_timeout = "3s"
clock_offset = "${off}ms"
clock_drift_ppm = $drift
truth_dir = "$TRUTH"
CFG
  local cam
  for cam in "$c0" "$c1"; do
    local name=${cam%%:*} phase_ms=${cam#*:}
    cat >> "$cfg" <<CFG
[[cameras]]
name = "$name"
backend = "sim"
device = "$name"
pixel_format = "$CAM_FMT"
width = $CAM_W
height = $CAM_H
fps = 25
field_order = "$CAM_ORDER"
[cameras.options]
rig = "$RIG"
motion = "crawl"
epoch_ns = "$EPOCH"
phase_ns = "$(python3 -c "print(round($phase_ms * 1e6))")"
edge_samples = "$EDGES"
ground_truth_dir = "$TRUTH/$id"
CFG
    if [ "$PRERENDER" -gt 0 ]; then
      printf 'cache_dir = "%s"\nprerender_frames = "%s"\n' "$CACHE" "$PRERENDER" >> "$cfg"
    fi
  done
}

start_node() {  # index [extra args]
  local i=$1; shift
  read -r id _ <<<"${NODE_SPECS[$((i - 1))]}"
  write_node_config "$i"
  "${NS_EXEC[@]}" ${NS_EXEC:+${P}n$i} "$NODE" session --config "$WORK/$id.toml" "$@" \
    >>"$WORK/$id.log" 2>&1 &
  PIDS+=("$!")
}

wait_synced() {  # count
  for _ in $(seq 100); do
    local n
    n=$(ctl status --json 2>/dev/null | python3 -c 'import json,sys; print(sum(1 for n in json.load(sys.stdin)["nodes"] if n.get("connected") and n.get("clock_synced")))' || echo 0)
    [ "$n" -ge "$1" ] && return 0
    sleep 0.1
  done
  echo "FAIL: only $n of $1 nodes synced" >&2; return 1
}

FAILS=0
take() {  # name seconds [analyzer args]
  local name=$1 secs=$2; shift 2
  local out; out=$(ctl start "$name")
  T0=$(python3 -c 'import json,sys; print(json.load(sys.stdin)["t0_ns"])' <<<"$out")
  TAKE_DIR=$NODES_ROOT/net/$(python3 -c 'import json,sys; d=json.load(sys.stdin); print(d["take"] + "_" + d["name"])' <<<"$out")
  sleep "$secs"
}
analyze() {  # take_dir [args]
  local dir=$1; shift
  if ! python3 "$HERE/analyze_take.py" --take-dir "$dir" --truth-dir "$TRUTH" "$@"; then
    FAILS=$((FAILS + 1)); echo "FAIL: $(basename "$dir")"
  fi
}
check() {  # description, command...
  local what=$1; shift
  if "$@"; then echo "ok: $what"; else echo "FAIL: $what"; FAILS=$((FAILS + 1)); fi
}

echo "== swimcap net session ($MODE, $([ "$NETNS" = 1 ] && echo "network namespaces $SUBNET.0/24" || echo loopback))"
if [ "$MODE" = pool ]; then
  # Pre-render every camera's frames into the cache first (once; the cache is keyed by scene,
  # camera, format and clock faults, not by the epoch), then film one world from an epoch
  # just ahead of the session: every camera of every node sees the same swimmer.
  PRERENDER=$(python3 -c "print(int(($POOL_SECS + 14) * 25))")
  mkdir -p "$CACHE"
  for i in 1 2 3; do
    write_node_config "$i"
    read -r id _ <<<"${NODE_SPECS[$((i - 1))]}"
    echo "pre-rendering $id's cameras ($PRERENDER frames each) into $CACHE ..."
    "$NODE" session --config "$WORK/$id.toml" --open-and-exit >>"$WORK/$id.log" 2>&1 ||
      { echo "FAIL: $id: cannot open its cameras (see $WORK/$id.log)"; exit 1; }
  done
fi
EPOCH=$(python3 -c 'import time; print(time.clock_gettime_ns(time.CLOCK_MONOTONIC) + 2_000_000_000)')
start_server 1
if [ "$MODE" = demo ] || [ "$MODE" = pool ]; then
  for i in 1 2 3; do start_node $i; done
else
  start_node 1; start_node 2
  start_node 3 --trigger-key "$WRONG_KEY"   # loss: n3 can never verify a trigger datagram
fi
wait_synced 3
sleep 4.5   # > 4 s of clock-sync samples so drift is fitted

if [ "$MODE" != demo ] && [ "$MODE" != pool ]; then
  in_ns srv "$PROBE" "$([ "$NETNS" = 1 ] && echo "$SUBNET.11:7702" || echo "127.0.0.1:$(node_trigger_port 1)")" "$KEY" "$SERVER_ADDR"
fi

CLEAN_SECS=3.5
[ "$MODE" = long ] && CLEAN_SECS=10
[ "$MODE" = demo ] && CLEAN_SECS=4
[ "$MODE" = pool ] && CLEAN_SECS=$POOL_SECS
STATUS_MID=
take clean "$CLEAN_SECS"
STATUS_MID=$(ctl status --json)
ctl stop > "$WORK/stop1.json"
MANIFEST=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["manifest"])' "$WORK/stop1.json")
echo "-- take clean: scheduled start, T0 = now + 250 ms"
analyze "$TAKE_DIR" --server-manifest "$MANIFEST"
check "server status carries per-camera stats during the take (fps, captured, written)" python3 -c '
import json,sys; s=json.loads(sys.argv[1])
for n in s["nodes"]:
    if not n.get("connected"): continue
    assert len(n["cameras"]) == 2, n
    for c in n["cameras"]:
        assert c["fps"] > 15 and c["frames_captured"] > 0 and c["frames_written"] > 0, (n["node"], c)
        assert set(c["drops"]) >= {"device_gap", "queue_overflow", "damaged", "write_error"}, c
        assert c["queue_capacity"] >= 50 and 0 <= c["queue_depth"] <= c["queue_capacity"], c' "$STATUS_MID"
check "the take record has frames_written from every node's STOP ack" python3 -c '
import json,sys; m=json.load(open(sys.argv[1])); t=m["take"]
assert t["frames_written_total"] > 0 and len(t["frames_written"]) == 3, t
for node, n in m["nodes"].items():
    cams = n["stop"]["cameras"]
    assert sum(c["frames_written"] for c in cams) == t["frames_written"][node], (node, cams, t)
    on_disk = {c["name"]: c["frames_written"] for c in n["node_manifest"]["cameras"]}
    assert all(on_disk[c["camera"]] == c["frames_written"] > 0 for c in cams), (node, cams, on_disk)' "$MANIFEST"
if [ "$MODE" = demo ] || [ "$MODE" = pool ]; then
  [ "$FAILS" = 0 ] && echo "$MODE: all nodes within limits" || echo "$MODE: $FAILS check(s) failed"
  if [ "$MODE" = pool ]; then
    echo "take folder: $TAKE_DIR"; echo "sim ground truth: $TRUTH/<node>/<camera>.truth.csv"; echo "session manifest: $MANIFEST"
  fi
  [ "$FAILS" = 0 ]; exit $?
fi
check "n3 (wrong trigger key) started via TCP" grep -q "take 001 start at T0 .* via tcp" "$WORK/n3.log"
check "n3 rejected the server's trigger datagrams (bad-mac)" grep -q "bad-mac=" "$TAKE_DIR/n3/session.json"
check "n1 counted the forged trigger" grep -q "bad-mac=1" "$TAKE_DIR/n1/session.json"
check "n1 counted the replayed trigger" grep -q "replayed=1" "$TAKE_DIR/n1/session.json"
check "n1 counted the stale trigger" grep -q "stale=1" "$TAKE_DIR/n1/session.json"
check "session manifest has every node's merged manifest" python3 -c '
import json,sys; m=json.load(open(sys.argv[1])); assert sorted(m["nodes"])==["n1","n2","n3"], m["nodes"].keys()
assert all(n["node_manifest"]["state"]=="stopped" and n["missing_acks"]==[] for n in m["nodes"].values())' "$MANIFEST"

echo "-- take faults: n2 link down 5 s mid-take, n4 joins late"
ctl start faults > "$WORK/start2.json"
TAKE2=$NODES_ROOT/net/002_faults
sleep 1
ip -n ${P}n2 link set ${P}v2 down
sleep 0.5
start_node 4
sleep 4.5
ip -n ${P}n2 link set ${P}v2 up
sleep 2
ctl stop > "$WORK/stop2.json"
MANIFEST2=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["manifest"])' "$WORK/stop2.json")
analyze "$TAKE2" --server-manifest "$MANIFEST2"
check "n4 found the server by broadcast (server = \"auto\")" grep -q "found the server at $SERVER_ADDR" "$WORK/n4.log"
check "n4 joined late and was told the take (started after T0)" python3 -c '
import json,sys; s=json.load(open(sys.argv[1])); m=json.load(open(sys.argv[2]))
assert s["t0_ns"] > m["take"]["t0_ns"], (s["t0_ns"], m["take"]["t0_ns"])
assert any(e["event"]=="node_connected" and e["node"]=="n4" for e in m["events"])' "$TAKE2/n4/session.json" "$MANIFEST2"

echo "-- take orphan: server killed (SIGKILL) 1.5 s into the take, back only after the nodes gave up"
ctl start orphan > "$WORK/start3.json"
T0_3=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["t0_ns"])' "$WORK/start3.json")
sleep 1.5
kill -KILL "$SERVER_PID"; wait "$SERVER_PID" 2>/dev/null || true
sleep 5   # orphan timeout 3 s + finishing
analyze "$NODES_ROOT/net/003_orphan" --t0 "$T0_3"
check "nodes say why they stopped (server gone)" grep -q "server gone" "$NODES_ROOT/net/003_orphan/n1/session.json"
start_server
wait_synced 4
check "nodes reconnected to the restarted server" grep -q '"node_reconnected"\|"node_connected".*"n1"' "$WORK/server/net/session.jsonl"
check "the restarted server resumed take 003 from its saved state" python3 -c '
import json,sys; s=json.loads(sys.argv[1]); assert s["state"] == "recording" and s["take"]["id"] == "003", s' "$(ctl status --json)"
ctl stop > "$WORK/stop3.json"
check "stopping the resumed take 003 collects every node's answer (what it kept before the orphan stop)" python3 -c '
import json,sys; r=json.load(open(sys.argv[1])); m=json.load(open(r["manifest"]))
assert m["finished_because"] == "all nodes acked stop", m["finished_because"]
assert any(e["event"] == "take_resumed_after_restart" for e in m["events"]), m["events"]
for n in ("n1", "n2", "n3", "n4"):
    assert m["nodes"][n]["stop"]["ok"] and m["take"]["frames_written"][n] > 0, (n, m["nodes"][n], m["take"])' "$WORK/stop3.json"

echo "-- take resume: server killed and restarted at once 1.5 s into the take; nodes keep recording and rejoin"
ctl start resume > "$WORK/start4.json"
sleep 1.5
kill -KILL "$SERVER_PID"; wait "$SERVER_PID" 2>/dev/null || true
start_server
sleep 2
ctl stop > "$WORK/stop4.json"
MANIFEST4=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["manifest"])' "$WORK/stop4.json")
analyze "$NODES_ROOT/net/004_resume" --server-manifest "$MANIFEST4"
check "every node rejoined take 004 and stopped at the operator's T1" python3 -c '
import json,sys,os
for n in ("n1", "n2", "n3", "n4"):
    s = json.load(open(os.path.join(sys.argv[1], n, "session.json")))
    assert s["rejoined_during_take"] >= 1 and s["stop_reason"] == "stop" and s["disconnects_during_take"] >= 1, (n, s)
m = json.load(open(sys.argv[2])); assert m["take"]["frames_written_total"] > 0, m["take"]' "$NODES_ROOT/net/004_resume" "$MANIFEST4"

echo "== net/session: $FAILS failure(s)"
[ "$FAILS" = 0 ]
