#!/usr/bin/env bash
# `make demo-console`: the poolside operator console on a live session on this machine: one
# swimcap-server with the console on and three capture nodes on loopback, each with two
# simulated pool cameras filming the crawl swimmer (pool6 rig at 160x120, so six rendered
# cameras fit on two cores). n3's bottom-2 camera loses 2% of its frames on purpose (sim
# drop_rate): its tile turns red while it drops during a take, then amber.
# The server makes the console token at first start; the script prints the URL and the token
# and keeps the session up until Ctrl-C.
#
#   deploy/demo/console_demo.sh [BUILD_DIR] [--headless SECONDS]
#     (or DEMO_CONSOLE_HEADLESS=SECONDS)  bounded run, no browser needed: waits until every
#     camera is live, records a take from the REST API (SECONDS plus the time the first
#     screenshot takes), screenshots the console in
#     headless Chromium while recording (console.png) and after the stop (console_takelog.png),
#     prints the take log, checks the recorded files and exits (non-zero on any failure).
#   DEMO_CONSOLE_OUT=DIR   where everything goes (default build/demo; console.png in it)
#   DEMO_CONSOLE_REQUIRE_SCREENSHOTS=1  headless: exit 77 (CTest SKIP) without chromium
#   DEMO_CONSOLE_LISTEN=HOST:PORT  console address (default 127.0.0.1:8080, a free port if taken;
#                          0.0.0.0:8080 to reach it from a tablet on the same network)
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
repo=$(cd "$here/../.." && pwd)
build=$repo/build/release
headless=${DEMO_CONSOLE_HEADLESS:-}
while [ $# -gt 0 ]; do
  case "$1" in
    --headless) headless=${2:?--headless needs SECONDS}; shift 2 ;;
    -h|--help) sed -n '2,20p' "$0"; exit 0 ;;
    *) build=$1; shift ;;
  esac
done
if [ -n "$headless" ] && ! [[ "$headless" =~ ^[0-9]+$ && "$headless" -ge 2 && "$headless" -le 600 ]]; then
  echo "console_demo: --headless SECONDS must be 2..600 (got '$headless')" >&2; exit 2
fi
build=$(cd "$build" && pwd)
server=$build/server/swimcap-server
client=$build/client/swimcap-client
for exe in "$server" "$client"; do
  [ -x "$exe" ] || { echo "console_demo: $exe is not built (run make build)" >&2; exit 1; }
done
out=${DEMO_CONSOLE_OUT:-$repo/build/demo}
work=$out/console-session
rm -rf "$work"
mkdir -p "$work/nodes" "$work/server"

pids=()
cleanup() {
  local rc=$?
  trap - EXIT INT TERM
  for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null || true; done
  sleep 0.5
  for p in "${pids[@]}"; do kill -KILL "$p" 2>/dev/null || true; wait "$p" 2>/dev/null || true; done
  if [ "$rc" -ne 0 ] && [ "$rc" -ne 130 ]; then echo "---- last log lines ($work)"; tail -n 8 "$work"/*.log 2>/dev/null || true; fi
  exit "$rc"
}
trap cleanup EXIT
trap 'echo; echo "console_demo: stopping"; exit 130' INT TERM

free_ports() {  # count -> that many free loopback ports
  python3 -c 'import socket,sys
ss=[socket.socket() for _ in range(int(sys.argv[1]))]
[s.bind(("127.0.0.1",0)) for s in ss]
print(" ".join(str(s.getsockname()[1]) for s in ss))' "$1"
}
port_free() { python3 -c 'import socket,sys; s=socket.socket(); s.bind((sys.argv[1], int(sys.argv[2])))' "$1" "$2" 2>/dev/null; }
read -r node_port clock_port ctl_port trig1 trig2 trig3 spare <<<"$(free_ports 7)"
listen=${DEMO_CONSOLE_LISTEN:-}
if [ -z "$listen" ]; then
  listen=127.0.0.1:8080
  [ -n "$headless" ] && listen=127.0.0.1:$spare
  port_free 127.0.0.1 8080 || listen=127.0.0.1:$spare
fi
console_port=${listen##*:}
url_host=${listen%:*}
[ "$url_host" = 0.0.0.0 ] && url_host=$(hostname -I 2>/dev/null | awk '{print $1}')
url="http://${url_host:-127.0.0.1}:$console_port/"

key=hex:$(od -An -tx1 -N32 /dev/urandom | tr -d ' \n')
od -An -tx1 -N16 /dev/urandom | tr -d ' \n' >"$work/control-token"
rig=$work/pool6_small.yaml
python3 "$repo/tests/net/scale_rig.py" "$repo/deploy/rigs/pool6.yaml" "$rig" 160 120

cat >"$work/server.toml" <<TOML
# make demo-console's server: no console token configured, so the server makes one at first
# start in <log_dir>/console.token and prints it once.
[session]
name = "pool"

[console]
listen = "$listen"
expected_nodes = ["n1", "n2", "n3"]
notes_file = "$work/server/console_notes.jsonl"
TOML
"$server" --config "$work/server.toml" --node-output-root "$work/nodes" --log-dir "$work/server" --bind 127.0.0.1 \
  --node-port "$node_port" --clock-port "$clock_port" --control-port "$ctl_port" \
  --trigger-target "127.0.0.1:$trig1" --trigger-target "127.0.0.1:$trig2" --trigger-target "127.0.0.1:$trig3" \
  --key "$key" --token-file "$work/control-token" --stop-ack-timeout-ms 4000 >"$work/server.log" 2>&1 &
pids+=("$!")
for _ in $(seq 100); do
  [ -s "$work/server/console.token" ] && python3 -c "import socket; socket.create_connection(('127.0.0.1',$console_port),0.2)" 2>/dev/null && break
  kill -0 "${pids[0]}" 2>/dev/null || { echo "console_demo: the server exited"; exit 1; }
  sleep 0.1
done
token=$(cat "$work/server/console.token" 2>/dev/null || true)
[ -n "$token" ] || { echo "console_demo: the server made no console token"; exit 1; }

# node id, trigger port, then camera:phase_ms[:drop_rate] twice (cameras of pool6)
node_specs=("n1 $trig1 lat-1:0 lat-2:13.7" "n2 $trig2 lat-3:7.1 lat-4:31.3" "n3 $trig3 bottom-1:19.9 bottom-2:3.3:0.02")
for spec in "${node_specs[@]}"; do
  read -r id trig c0 c1 <<<"$spec"
  cfg=$work/$id.toml
  cat >"$cfg" <<CFG
[node]
name = "$id"
output_root = "$work/nodes"
reserve_mib = 16
[recording]
ffv1_threads = 1
sync_interval = "500ms"
[session]
server = "127.0.0.1"
server_port = $node_port
clock_port = $clock_port
trigger_port = $trig
key = "$key"
CFG
  for cam in "$c0" "$c1"; do
    IFS=: read -r name phase_ms drop <<<"$cam"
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
rig = "$rig"
motion = "crawl"
phase_ns = "$(python3 -c "print(round($phase_ms * 1e6))")"
edge_samples = "1"
CFG
    [ -n "$drop" ] && printf 'drop_rate = "%s"\n' "$drop" >>"$cfg"
  done
  "$client" session --config "$cfg" >"$work/$id.log" 2>&1 &
  pids+=("$!")
done

api() {  # METHOD PATH [JSON]
  if [ "$1" = GET ]; then
    curl -sS --noproxy '*' -H "Authorization: Bearer $token" "http://127.0.0.1:$console_port$2"
  else
    local body=${3:-'{}'}
    curl -sS --noproxy '*' -H "Authorization: Bearer $token" -H 'Content-Type: application/json' -d "$body" \
      "http://127.0.0.1:$console_port$2"
  fi
}
wait_ready() {  # seconds: until Start is allowed (every expected camera live)
  local i
  for i in $(seq $(( $1 * 2 ))); do
    api GET /api/state 2>/dev/null | python3 -c 'import json,sys; sys.exit(0 if json.load(sys.stdin).get("can_start") else 1)' \
      2>/dev/null && return 0
    for p in "${pids[@]}"; do kill -0 "$p" 2>/dev/null || { echo "console_demo: a process exited early"; return 1; }; done
    sleep 0.5
  done
  echo "console_demo: not every camera became live within $1 s; blockers:"
  api GET /api/state | python3 -c 'import json,sys; [print("  " + b) for b in json.load(sys.stdin)["start_blockers"]]' || true
  return 1
}

echo "console_demo: server + 3 nodes x 2 simulated pool cameras (logs in $work)"
echo "console_demo: waiting for every camera to be live ..."
wait_ready 60
cat <<MSG

  swimcap operator console:  $url
  login token:               $token
  (saved by the server in $work/server/console.token)

  n3/bottom-2 drops 2% of its frames on purpose: watch its tile turn red during a take.
MSG

if [ -z "$headless" ]; then
  echo "  Ctrl-C stops the session. Takes are written below $work/nodes/pool/"
  wait "${pids[0]}"
  echo "console_demo: the server exited"; exit 1
fi

# ---- headless: a take from the REST API, screenshots, the take log, the files ----------------
echo "console_demo: headless run: a ${headless} s take, screenshots by headless Chromium"
chromium=${CHROMIUM:-/usr/bin/chromium}
shoot=1
[ -x "$chromium" ] && [ -d "$repo/node_modules/playwright-core" ] && command -v node >/dev/null || shoot=0
if [ "$shoot" = 0 ]; then
  echo "console_demo: no chromium or node_modules/playwright-core (make deps): no screenshots"
  # CTest (console/demo) wants the screenshot: SKIP there rather than pass without it.
  [ "${DEMO_CONSOLE_REQUIRE_SCREENSHOTS:-0}" = 1 ] && exit 77
fi
start=$(api POST /api/take/start '{"name":"crawl1"}')
echo "$start" | python3 -c 'import json,sys; r=json.load(sys.stdin); sys.exit(0 if r.get("ok") else "start refused: %s" % r)'
half=$(( headless / 2 ))
sleep "$half"
if [ "$shoot" = 1 ]; then
  URL="http://127.0.0.1:$console_port/" TOKEN="$token" OUT="$out/console.png" CHROMIUM="$chromium" \
    PLAYWRIGHT_CORE="$repo/node_modules/playwright-core" WAIT_FOR=recording \
    node "$repo/tests/console/screenshot.js" >"$work/shot.log" 2>&1 || { cat "$work/shot.log"; exit 1; }
  echo "console_demo: $(cat "$work/shot.log")"
fi
sleep $(( headless - half ))
api POST /api/take/stop >"$work/stop.json"
python3 -c 'import json,sys; r=json.load(open(sys.argv[1])); sys.exit(0 if r.get("ok") else "stop failed: %s" % r)' "$work/stop.json"
sleep 2  # the nodes' last status reports after the stop
if [ "$shoot" = 1 ]; then
  URL="http://127.0.0.1:$console_port/" TOKEN="$token" OUT="$out/console_takelog.png" CHROMIUM="$chromium" \
    PLAYWRIGHT_CORE="$repo/node_modules/playwright-core" WAIT_FOR=takelog \
    node "$repo/tests/console/screenshot.js" >"$work/shot.log" 2>&1 || { cat "$work/shot.log"; exit 1; }
  echo "console_demo: $(cat "$work/shot.log")"
fi
api GET /api/takes >"$work/takes.json"
python3 - "$work/takes.json" "$work/nodes" <<'PY'
import glob, json, os, sys
takes = json.load(open(sys.argv[1]))["takes"]
t = [x for x in takes if x["id"] == "001"]
if not t: sys.exit("take 001 not in the take log")
t = t[0]
print("take log: %s %s, %s, %.1f s" % (t["id"], t["name"], t["outcome"], (t["duration_ns"] or 0) / 1e9))
bad = 0
for node in ("n1", "n2", "n3"):
    n = t["nodes"].get(node)
    if not n: print("  %s: missing" % node); bad += 1; continue
    print("  %s: %d frames (%s), %d drops" % (node, n["frames"], "acked at stop" if n.get("frames_acked") else "status", n["drops"]))
    bad += n["frames"] == 0
cams = t.get("cameras", {})
for cam, c in sorted(cams.items()):
    folder = glob.glob(os.path.join(sys.argv[2], "pool", "001_*", cam.split("/")[0]))
    csv = os.path.join(folder[0], cam.split("/")[1] + ".frames.csv") if folder else ""
    rows = sum(1 for _ in open(csv)) - 1 if csv and os.path.exists(csv) else 0
    print("    %-12s %4d frames, %d drops%s; frames.csv on disk: %d rows" %
          (cam, c["frames"], c["drops"], " (" + c["drops_text"] + ")" if c["drops"] else "", rows))
    bad += c["frames"] == 0 or rows == 0
if len(cams) != 6: print("  expected 6 cameras in the take log, got %d" % len(cams)); bad += 1
sys.exit(1 if bad else 0)
PY
if [ "$shoot" = 1 ]; then
  for png in "$out/console.png" "$out/console_takelog.png"; do
    [ "$(head -c 8 "$png" | od -An -tx1 | tr -d ' \n')" = 89504e470d0a1a0a ] || { echo "console_demo: $png is not a PNG"; exit 1; }
  done
  echo "console_demo: screenshots $out/console.png $out/console_takelog.png"
fi
echo "console_demo: done"
