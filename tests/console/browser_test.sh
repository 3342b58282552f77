#!/usr/bin/env bash
# Operator console end to end in a real headless Chromium (playwright-core): one
# swimcap-server with the console on, two capture nodes with two rendered sim cameras each on
# loopback; the browser logs in, sees the camera tiles, starts a take, sees it recording with
# live thumbnails and the nodes' own per-camera fps and frame counts, stops it, finds it in the
# take log with frames per camera, adds a note, and sees the alert when a node dies; then the
# recorded files are checked on disk (frames.csv rows, media file readable by ffprobe).
#   tests/console/browser_test.sh [build_dir]   (CTest: console/browser)
#   SWIMCAP_CONSOLE_SCREENSHOTS=docs/img  also writes the screenshots there.
# Exit 77 (CTest SKIP) when chromium or node_modules/playwright-core is missing.
set -euo pipefail
HERE=$(cd "$(dirname "$0")" && pwd)
SRC=${SWIMCAP_SOURCE_DIR:-$(cd "$HERE/../.." && pwd)}
BUILD=${1:-${SWIMCAP_BINARY_DIR:-$SRC/build/release}}
CHROMIUM=${CHROMIUM:-/usr/bin/chromium}
if [ ! -x "$CHROMIUM" ]; then echo "SKIP: $CHROMIUM not installed (apt-get install chromium)"; exit 77; fi
if [ ! -d "$SRC/node_modules/playwright-core" ]; then
  echo "SKIP: $SRC/node_modules/playwright-core missing (run: npm ci --prefix $SRC)"; exit 77
fi
command -v node >/dev/null || { echo "SKIP: node not installed"; exit 77; }
SERVER=$BUILD/server/swimcap-server
NODE=${SWIMCAP_CLIENT_SESSION:-$BUILD/client/session/swimcap-client-session}
for exe in "$SERVER" "$NODE"; do [ -x "$exe" ] || { echo "FAIL: $exe not built" >&2; exit 1; }; done

WORK=$(mktemp -d /tmp/swimcap-console.XXXXXX)
PIDS=()
cleanup() {
  local rc=$?
  for pid in "${PIDS[@]}"; do kill -TERM "$pid" 2>/dev/null || true; done
  sleep 0.3
  for pid in "${PIDS[@]}"; do kill -KILL "$pid" 2>/dev/null || true; wait "$pid" 2>/dev/null || true; done
  if [ "$rc" -ne 0 ] && [ "$rc" -ne 77 ]; then echo "---- logs ($WORK)"; tail -n 20 "$WORK"/*.log 2>/dev/null || true; fi
  if [ "${KEEP:-0}" = 1 ]; then echo "kept $WORK"; else rm -rf "$WORK"; fi
  exit "$rc"
}
trap cleanup EXIT

# Free loopback ports: let the kernel pick, per run.
ports=$(python3 -c 'import socket
ss=[socket.socket() for _ in range(6)]
[s.bind(("127.0.0.1",0)) for s in ss]
print(" ".join(str(s.getsockname()[1]) for s in ss))')
read -r NODE_PORT CLOCK_PORT CTL_PORT CONSOLE_PORT TRIG1 TRIG2 <<<"$ports"
KEY=hex:$(od -An -tx1 -N32 /dev/urandom | tr -d ' \n')
od -An -tx1 -N16 /dev/urandom | tr -d ' \n' > "$WORK/control-token"
CONSOLE_TOKEN=$(od -An -tx1 -N12 /dev/urandom | tr -d ' \n')
mkdir -p "$WORK/nodes" "$WORK/server"
cat > "$WORK/server.toml" <<TOML
[session]
name = "pool"

[console]
listen = "127.0.0.1:$CONSOLE_PORT"
token = "$CONSOLE_TOKEN"
expected_nodes = ["n1", "n2"]
notes_file = "$WORK/server/console_notes.jsonl"
# The nodes record a few MiB under $WORK: the 2 GiB default would block Start on a test
# machine short of disk, which is not what this test is about (console/state tests it).
low_disk_mib = 64
TOML

# The nodes' rig (pool6 at 160x120), made while the server starts.
RIG=$WORK/pool6_small.yaml
python3 "$SRC/tests/net/scale_rig.py" "$SRC/deploy/rigs/pool6.yaml" "$RIG" 160 120 &
RIG_PID=$!
"$SERVER" --config "$WORK/server.toml" --node-output-root "$WORK/nodes" --log-dir "$WORK/server" --bind 127.0.0.1 \
  --node-port "$NODE_PORT" --clock-port "$CLOCK_PORT" --control-port "$CTL_PORT" \
  --trigger-target "127.0.0.1:$TRIG1" --trigger-target "127.0.0.1:$TRIG2" --key "$KEY" \
  --token-file "$WORK/control-token" --stop-ack-timeout-ms 4000 >"$WORK/server.log" 2>&1 &
PIDS+=("$!")
# (bash's /dev/tcp, not a python3 per try: each python3 start costs ~1 s on a loaded machine)
for _ in $(seq 100); do
  (exec 3<>"/dev/tcp/127.0.0.1/$CONSOLE_PORT") 2>/dev/null && break
  sleep 0.1
done

# Nodes take their cameras from a node config ([[cameras]], client/node_config.h): here two
# rendered sim pool cameras each (pool6 at 160x120, cheap enough for two shared cores).
wait "$RIG_PID" || { echo "FAIL: scale_rig.py"; exit 1; }
start_node() {  # id trigger_port camera:phase_ms camera:phase_ms
  local cfg=$WORK/$1.toml cam name phase
  cat >"$cfg" <<CFG
[node]
name = "$1"
output_root = "$WORK/nodes"
reserve_mib = 16
[recording]
ffv1_threads = 1
sync_interval = "500ms"
[session]
server = "127.0.0.1"
server_port = $NODE_PORT
clock_port = $CLOCK_PORT
trigger_port = $2
key = "$KEY"
CFG
  for cam in "$3" "$4"; do
    name=${cam%%:*}; phase=${cam#*:}
    cat >>"$cfg" <<CFG
[[cameras]]
name = "$name"
backend = "sim"
device = "$name"
pixel_format = "gray"
width = 160
height = 120
fps = 25
field_order = "progressive"
[cameras.options]
rig = "$RIG"
motion = "crawl"
phase_ns = "$(awk -v ms="$phase" 'BEGIN { printf "%d", ms * 1e6 + 0.5 }')"
edge_samples = "1"
CFG
  done
  "$NODE" --config "$cfg" >"$WORK/$1.log" 2>&1 &
  PIDS+=("$!")
}
CAMS=(lat-1 lat-2 lat-3 lat-4)
start_node n1 "$TRIG1" "${CAMS[0]}:0" "${CAMS[1]}:13.7"
start_node n2 "$TRIG2" "${CAMS[2]}:7.1" "${CAMS[3]}:31.3"
NODE2_PID=${PIDS[-1]}

SHOTS=$WORK/shots
mkdir -p "$SHOTS"
set +e
URL="http://127.0.0.1:$CONSOLE_PORT/" TOKEN="$CONSOLE_TOKEN" SHOTS="$SHOTS" NODE2_PID="$NODE2_PID" \
  CHROMIUM="$CHROMIUM" PLAYWRIGHT_CORE="$SRC/node_modules/playwright-core" node "$HERE/browser_test.js" > "$WORK/browser.out" 2>"$WORK/browser.log"
rc=$?
set -e
cat "$WORK/browser.out"
if [ "$rc" -ne 0 ]; then echo "FAIL: browser run (exit $rc)"; tail -n 30 "$WORK/browser.log"; exit 1; fi

if [ -n "${SWIMCAP_CONSOLE_SCREENSHOTS:-}" ]; then
  mkdir -p "$SWIMCAP_CONSOLE_SCREENSHOTS"
  cp "$SHOTS"/console_*.png "$SWIMCAP_CONSOLE_SCREENSHOTS"/
  echo "screenshots -> $SWIMCAP_CONSOLE_SCREENSHOTS"
fi

# The take the browser recorded, on disk: both nodes, both cameras.
TAKE_DIR=$(ls -d "$WORK"/nodes/pool/001_* 2>/dev/null | head -n1)
[ -n "$TAKE_DIR" ] || { echo "FAIL: no take folder under $WORK/nodes/pool"; ls -R "$WORK/nodes" | head -20; exit 1; }
FAILS=0
PROBES=()
# Every media file decoded to the end by ffprobe, all four at once (one per core is enough).
for nc in "n1 ${CAMS[0]}" "n1 ${CAMS[1]}" "n2 ${CAMS[2]}" "n2 ${CAMS[3]}"; do
  read -r node cam <<<"$nc"
  media=$(ls "$TAKE_DIR/$node/$cam".{mkv,dv} 2>/dev/null | head -n1 || true)
  [ -n "$media" ] || continue
  ffprobe -v error -count_frames -select_streams v:0 -show_entries stream=nb_read_frames \
    -of csv=p=0 "$media" >"$WORK/probe-$node-$cam" 2>&1 &
  PROBES+=("$!")
done
for pid in "${PROBES[@]}"; do wait "$pid" || true; done  # (not a bare wait: the server still runs)
for nc in "n1 ${CAMS[0]}" "n1 ${CAMS[1]}" "n2 ${CAMS[2]}" "n2 ${CAMS[3]}"; do
  read -r node cam <<<"$nc"
  csv="$TAKE_DIR/$node/$cam.frames.csv"
  media=$(ls "$TAKE_DIR/$node/$cam".{mkv,dv} 2>/dev/null | head -n1 || true)
  rows=$( [ -f "$csv" ] && tail -n +2 "$csv" | grep -c . || echo 0)
  if [ "$rows" -lt 25 ] || [ -z "$media" ]; then
    echo "FAIL: $node/$cam: $rows frame rows, media '${media}'"; FAILS=$((FAILS + 1)); continue
  fi
  probed=$(cat "$WORK/probe-$node-$cam" 2>/dev/null || true)
  if ! [[ "$probed" =~ ^[0-9]+$ ]] || [ "$probed" -lt 25 ]; then
    echo "FAIL: ffprobe reads '${probed}' frames of $media"; FAILS=$((FAILS + 1)); continue
  fi
  echo "ok: $node/$cam: $rows frames.csv rows, ffprobe reads $probed frames of $(basename "$media")"
done
grep -q '"kind":"note"' "$WORK/server/console_notes.jsonl" || { echo "FAIL: note not in console_notes.jsonl"; FAILS=$((FAILS + 1)); }
[ "$FAILS" -eq 0 ] || exit 1
echo "PASS: console/browser"
