#!/usr/bin/env bash
# End to end on a REAL recorded take: one swimcap-server and two swimcap-client session nodes
# on loopback ports, each node with one simulated PAL pool camera (lat-1 as FFV1, bottom-1
# as PAL DV) and an injected node clock error (n1 -37 ms / +40 ppm, n2 +250 ms / -60 ppm;
# the clock-sync exchange and the frame timestamps see it alike), free-running cameras with
# their own phases and frame-rate errors, a dropped frame on bottom-1. Then:
#   1. `swimcap-process timing` refits both node clocks from the take's clock samples,
#      fits every camera's frame clock and builds the frame sets; check_frame_sets.py
#      checks every residual against the sim's ground truth (<= 0.1 ms), that every pick
#      is the truly nearest field, and the dropped frame in the report.
#   2. `swimcap-process deinterlace` on both node folders: field-native fields (half height,
#      bottom first, their own times = timing's field times) and bwdif bob, each compared
#      with FFmpeg's own separatefields / bwdif=send_field on the same media file (PSNR);
#      bad options and a missing camera are named.
# A sim camera stamps a frame when its thread wakes up to deliver it, so every timestamp is
# late by at least the wake-up latency: with the default 50 us timer slack and normal
# scheduling on a loaded machine that floor is 60-170 us and changes during the take. The
# nodes therefore run as a capture node with realtime settings would (SCHED_FIFO via chrt,
# 1 ns timer slack), so the 0.1 ms bound measures the timing stage, not the scheduler; where
# that is not allowed the script says so and checks against 0.1 ms + the floor measured
# in the sim's truth (true_delivery_ns).
#
# usage: timing_session_test.sh <build dir>     (KEEP=1 keeps the work folder)
set -euo pipefail
BUILD=$(cd "$1" && pwd)
SRC=${SWIMCAP_SOURCE_DIR:-$(cd "$(dirname "$0")/../.." && pwd)}
SERVER=$BUILD/server/swimcap-server
CTL=$BUILD/server/swimcapctl
NODE=$BUILD/client/swimcap-client
PROCESS=$BUILD/processing/swimcap-process
for exe in "$SERVER" "$CTL" "$NODE" "$PROCESS"; do
  [ -x "$exe" ] || { echo "FAIL: $exe not built" >&2; exit 1; }
done
WORK=$(mktemp -d /tmp/swimcap-timing.XXXXXX)
PIDS=()
cleanup() {
  local rc=$?
  for pid in "${PIDS[@]}"; do kill -TERM "$pid" 2>/dev/null || true; done
  sleep 0.3
  for pid in "${PIDS[@]}"; do kill -KILL "$pid" 2>/dev/null || true; wait "$pid" 2>/dev/null || true; done
  if [ "$rc" -ne 0 ]; then echo "---- logs ($WORK)"; tail -n 12 "$WORK"/*.log 2>/dev/null || true; fi
  if [ "${KEEP:-0}" = 1 ]; then echo "kept $WORK"; else rm -rf "$WORK"; fi
  exit "$rc"
}
trap cleanup EXIT
# Lower timer slack for this shell's children (inherited) and realtime scheduling for the
# nodes; neither is fatal where not allowed.
RT=()
TOLERANCE_EXTRA=0
echo 1 > /proc/$$/timerslack_ns 2>/dev/null || { echo "NOTE: cannot lower the timer slack"; TOLERANCE_EXTRA=1; }
if command -v chrt > /dev/null && chrt -f 5 true 2> /dev/null; then RT=(chrt -f 5); else
  echo "NOTE: no SCHED_FIFO (chrt): the tolerance includes the measured wake-up floor"; TOLERANCE_EXTRA=1
fi

BASE=$(( 21000 + ($$ % 400) * 10 ))
NODE_PORT=$BASE; CLOCK_PORT=$((BASE + 1)); CTL_PORT=$((BASE + 2)); TRIG1=$((BASE + 3)); TRIG2=$((BASE + 4))
KEY=hex:$(od -An -tx1 -N32 /dev/urandom | tr -d ' \n')
od -An -tx1 -N16 /dev/urandom | tr -d ' \n' > "$WORK/token"
ROOT=$WORK/nodes; TRUTH=$WORK/truth; CACHE=$WORK/cache
mkdir -p "$ROOT" "$TRUTH" "$CACHE" "$WORK/server"
FRAMES=110   # from the epoch: ~0.5 s before T0, a 2.4 s take, the stop lead and a margin

# node_config NAME CAMERA FORMAT PHASE_NS DRIFT_PPM EXTRA_OPTIONS EPOCH_NS
node_config() {
  cat > "$WORK/$1.toml" <<TOML
[node]
name = "$1"
output_root = "$ROOT"
reserve_mib = 16
[recording]
codec = "ffv1"
sync_interval = "1s"
[[cameras]]
name = "$2"
backend = "sim"
device = "$2"
pixel_format = "$3"
width = 720
height = 576
fps = 25
field_order = "bottom-first"
[cameras.options]
rig = "$SRC/deploy/rigs/pool6.yaml"
motion = "crawl"
edge_samples = "1"
cache_dir = "$CACHE"
prerender_frames = "$FRAMES"
phase_ns = "$4"
drift_ppm = "$5"
ground_truth_dir = "$TRUTH"
$6
TOML
  if [ -n "$7" ]; then echo "epoch_ns = \"$7\"" >> "$WORK/$1.toml"; fi
}
configs() {  # EPOCH_NS
  node_config n1 lat-1 yuv420p 3100000 40 "" "$1"
  node_config n2 bottom-1 dv 25200000 -30 'drop_frames = "40"' "$1"
}

echo "== pre-rendering $FRAMES frames of lat-1 and bottom-1 (both cores)"
configs ""
"$NODE" session --config "$WORK/n1.toml" --open-and-exit > "$WORK/prerender-n1.log" 2>&1 &
p1=$!
"$NODE" session --config "$WORK/n2.toml" --open-and-exit > "$WORK/prerender-n2.log" 2>&1 &
p2=$!
wait $p1 || { echo "FAIL: pre-render n1"; exit 1; }
wait $p2 || { echo "FAIL: pre-render n2"; exit 1; }

EPOCH=$(python3 -c 'import time; print(time.monotonic_ns() + 4_000_000_000)')
configs "$EPOCH"
"$SERVER" --session timing --node-output-root "$ROOT" --log-dir "$WORK/server" --bind 127.0.0.1 \
  --node-port $NODE_PORT --clock-port $CLOCK_PORT --control-port $CTL_PORT \
  --trigger-target 127.0.0.1:$TRIG1 --trigger-target 127.0.0.1:$TRIG2 --key "$KEY" --token-file "$WORK/token" \
  > "$WORK/server.log" 2>&1 &
PIDS+=($!)
ctl() { "$CTL" --port $CTL_PORT --token-file "$WORK/token" "$@"; }
for _ in $(seq 50); do ctl status > /dev/null 2>&1 && break; sleep 0.1; done
"${RT[@]}" "$NODE" session --config "$WORK/n1.toml" --server 127.0.0.1 --server-port $NODE_PORT --clock-port $CLOCK_PORT \
  --trigger-port $TRIG1 --key "$KEY" --clock-offset-ms -37 --clock-drift-ppm 40 --truth-dir "$TRUTH" \
  > "$WORK/n1.log" 2>&1 &
PIDS+=($!)
"${RT[@]}" "$NODE" session --config "$WORK/n2.toml" --server 127.0.0.1 --server-port $NODE_PORT --clock-port $CLOCK_PORT \
  --trigger-port $TRIG2 --key "$KEY" --clock-offset-ms 250 --clock-drift-ppm -60 --truth-dir "$TRUTH" \
  > "$WORK/n2.log" 2>&1 &
PIDS+=($!)
synced=0
for _ in $(seq 100); do
  synced=$(ctl status --json 2>/dev/null | python3 -c 'import json,sys; print(sum(1 for n in json.load(sys.stdin)["nodes"] if n.get("connected") and n.get("clock_synced")))' 2>/dev/null || echo 0)
  [ "$synced" -ge 2 ] && break
  sleep 0.1
done
[ "$synced" -ge 2 ] || { echo "FAIL: only $synced of 2 nodes synced"; exit 1; }
# Start the take just after the cameras' first frame (the epoch).
python3 -c "import time; time.sleep(max(0, ($EPOCH + 200_000_000 - time.monotonic_ns()) / 1e9))"
START=$(ctl start crawl)
sleep 2.4
ctl stop > "$WORK/stop.json"
TAKE=$ROOT/timing/$(python3 -c 'import json,sys; d=json.load(sys.stdin); print(d["take"] + "_" + d["name"])' <<<"$START")
for _ in $(seq 100); do
  s1=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["state"])' "$TAKE/n1/manifest.json" 2>/dev/null || echo none)
  s2=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["state"])' "$TAKE/n2/manifest.json" 2>/dev/null || echo none)
  [ "$s1" = stopped ] && [ "$s2" = stopped ] && break
  sleep 0.1
done
[ "$s1" = stopped ] && [ "$s2" = stopped ] || { echo "FAIL: take not stopped ($s1, $s2)"; exit 1; }
for n in n1 n2; do [ -s "$TAKE/$n/clock_samples.csv" ] || { echo "FAIL: $n has no clock_samples.csv"; exit 1; }; done
echo "== take $TAKE recorded"

FAILS=0
check() { local what=$1; shift; if "$@"; then echo "ok: $what"; else echo "FAIL: $what"; FAILS=$((FAILS + 1)); fi; }

echo "== 1. timing"
"$PROCESS" timing --take "$TAKE" --out-dir "$WORK/timing" --timestamp-delay-ms 42 | tee "$WORK/timing.log"
check "both clocks refitted" test "$(grep -c 'refit:' "$WORK/timing.log")" = 2
FLOOR=()
[ "$TOLERANCE_EXTRA" = 1 ] && FLOOR=(--plus-delivery-floor)
check "frame sets vs ground truth" python3 "$SRC/processing/timing/check_frame_sets.py" --sets "$WORK/timing/frame_sets.csv" \
  --take "$TAKE" --truth "$TRUTH" --tolerance-us 100 "${FLOOR[@]}" --min-sets 80 --cameras-csv "$WORK/timing/cameras.csv" \
  --dropped bottom-1=1 --dropped lat-1=0
# Without the offline refit the injected node clocks are only as good as the online mapping.
"$PROCESS" timing --take "$TAKE" --out-dir "$WORK/timing-raw" --timestamp-delay-ms 42 --no-refit --no-frame-clock-fit \
  > /dev/null
python3 "$SRC/processing/timing/check_frame_sets.py" --sets "$WORK/timing-raw/frame_sets.csv" --take "$TAKE" \
  --truth "$TRUTH" --tolerance-us 100 --min-sets 80 | grep -v '^FAIL' | sed 's/^/  without refit and frame clock fit: /' || true

echo "== 2. deinterlace"
"$PROCESS" deinterlace --input "$TAKE/n1" --output "$WORK/fields" --gray --timestamp-delay-ms 42 > "$WORK/deint1.log" 2>&1
"$PROCESS" deinterlace --input "$TAKE/n2" --output "$WORK/fields" --gray --timestamp-delay-ms 42 \
  --rig "$SRC/deploy/rigs/pool6.yaml" > "$WORK/deint2.log" 2>&1
"$PROCESS" deinterlace --input "$TAKE/n2" --output "$WORK/bob" --gray --mode bwdif > "$WORK/deint3.log" 2>&1
frames_of() { awk -F, 'NR > 1 && $1 >= 0' "$TAKE/$1/$2.frames.csv" | wc -l; }
check "field-native lat-1: two 720x288 fields per frame, bottom first" python3 - "$WORK/fields/lat-1/fields.csv" "$(frames_of n1 lat-1)" <<'PY'
import csv, sys
rows = list(csv.DictReader(open(sys.argv[1])))
n = int(sys.argv[2])
assert len(rows) == 2 * n, (len(rows), n)
assert all(r["width"] == "720" and r["height"] == "288" for r in rows)
assert all(r["parity"] == ("bottom" if r["field"] == "0" else "top") for r in rows)
assert all(r["row_offset"] == ("1" if r["parity"] == "bottom" else "0") for r in rows)
PY
check "field times = timing's field_times.csv" python3 - "$WORK/fields" "$WORK/timing/field_times.csv" <<'PY'
import csv, sys
want = {(r["camera"], r["frame"], r["field"]): r["session_ns"] for r in csv.DictReader(open(sys.argv[2]))}
n = 0
for cam in ("lat-1", "bottom-1"):
    for r in csv.DictReader(open(f"{sys.argv[1]}/{cam}/fields.csv")):
        assert r["session_ns"] == want[(cam, r["frame"], r["field"])], (cam, r)
        n += 1
assert n == len(want), (n, len(want))
PY
check "field rigs: fy halved" python3 - "$WORK/fields/rig_bottom.yaml" <<'PY'
import sys
t = open(sys.argv[1]).read()
assert "height: 288" in t, t[:400]
PY
psnr() {  # ours_pattern theirs_pattern -> average PSNR (dB), 99 if identical
  ffmpeg -v info -nostats -i "$1" -i "$2" -lavfi "[0][1]psnr" -f null - 2>&1 | \
    sed -n 's/.*PSNR.* average:\([0-9.inf]*\).*/\1/p' | sed 's/inf/99/' | tail -1
}
# -fps_mode passthrough: one picture per decoded field. An image sequence is otherwise written
# at a constant rate, and a frame the sim delivered late under load (its PTS is the session
# time) made FFmpeg duplicate pictures, misaligning every field after it (PSNR 31 dB).
ffmpeg -v error -i "$TAKE/n1/lat-1.mkv" -vf "setfield=bff,separatefields,scale=out_range=full,format=gray" \
  -fps_mode passthrough -start_number 0 "$WORK/ff_lat_%06d.png"
ffmpeg -v error -i "$TAKE/n2/bottom-1.dv" -vf "separatefields,scale=out_range=full,format=gray" \
  -fps_mode passthrough -start_number 0 "$WORK/ff_bottom_%06d.png"
ffmpeg -v error -i "$TAKE/n2/bottom-1.dv" -vf "bwdif=mode=send_field:parity=auto:deint=all,scale=out_range=full,format=gray" \
  -fps_mode passthrough -start_number 0 "$WORK/ff_bob_%06d.png"
check "field-native lat-1: as many fields as ffmpeg" \
  test "$(ls "$WORK"/ff_lat_*.png | wc -l)" = "$(ls "$WORK"/fields/lat-1/field_*.png | wc -l)"
p_lat=$(psnr "$WORK/fields/lat-1/field_%06d.png" "$WORK/ff_lat_%06d.png")
p_bottom=$(psnr "$WORK/fields/bottom-1/field_%06d.png" "$WORK/ff_bottom_%06d.png")
p_bob=$(psnr "$WORK/bob/bottom-1/field_%06d.png" "$WORK/ff_bob_%06d.png")
echo "PSNR vs ffmpeg: field-native lat-1 (FFV1) $p_lat dB, field-native bottom-1 (DV) $p_bottom dB, bwdif bob bottom-1 $p_bob dB"
check "field-native lat-1 = ffmpeg separatefields (>= 40 dB)" python3 -c "import sys; sys.exit(0 if float('$p_lat') >= 40 else 1)"
check "field-native bottom-1 = ffmpeg separatefields (>= 40 dB)" python3 -c "import sys; sys.exit(0 if float('$p_bottom') >= 40 else 1)"
check "bwdif bob bottom-1 = ffmpeg bwdif send_field (>= 35 dB)" python3 -c "import sys; sys.exit(0 if float('$p_bob') >= 35 else 1)"
check "bob: as many fields as ffmpeg" test "$(ls "$WORK"/bob/bottom-1/field_*.png | wc -l)" = "$(ls "$WORK"/ff_bob_*.png | wc -l)"
if "$PROCESS" deinterlace --input "$TAKE/n1" --output "$WORK/x" --mode bob 2> "$WORK/err"; then echo "FAIL: --mode bob accepted"; FAILS=$((FAILS + 1)); fi
check "bad mode named" grep -q "option mode: expected field-native, yadif, bwdif or weave" "$WORK/err"
if "$PROCESS" deinterlace --input "$TAKE/n1" --output "$WORK/x" --cameras lat-9 2> "$WORK/err"; then echo "FAIL: lat-9 accepted"; FAILS=$((FAILS + 1)); fi
check "missing camera named" grep -q "manifest.json: cameras: no camera 'lat-9' (it has: lat-1)" "$WORK/err"

echo "== timing session test: $FAILS failure(s)"
[ "$FAILS" = 0 ]
