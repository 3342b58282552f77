#!/usr/bin/env bash
# Records a simulated pool take on this machine with `swimcap-client record` (one node,
# several sim cameras of the pool6 rig filming one world): an empty-pool take for the
# background models, then the swimmer. Used by tests/e2e and bench/bench_pipeline; the
# networked 3-node variant is deploy/demo/demo.sh.
#
#   record_sim_take.sh BUILD_DIR OUT_DIR [--seconds 4] [--empty-seconds 1.2]
#                      [--cameras lat-1,lat-2,lat-3,lat-4,bottom-1,bottom-2] [--motion crawl]
#                      [--only empty|swim]
#
# Writes OUT_DIR/takes/empty/sim-node/, OUT_DIR/takes/swim/sim-node/ (the take folders),
# OUT_DIR/truth/ (the sim's per-camera ground truth of the swim take), OUT_DIR/rig.yaml,
# and keeps the pre-render cache in OUT_DIR/sim-cache (a second run reuses it).
# Every camera of a take gets the same world epoch (epoch_ns), so they film the same
# instant; each has its own phase (free-running cameras) and a small frame-rate error.
# The take holds at least the asked seconds (more when the cameras open quickly: cut it
# with pipeline.toml [timing] duration). SIM_TAKE_LEAD / SIM_TAKE_LATE (s, default 6 / 4)
# trade waiting against pre-rendering.
set -euo pipefail
build=$(cd "$1" && pwd); out=$2; shift 2
seconds=4; empty_seconds=1.2; cameras=lat-1,lat-2,lat-3,lat-4,bottom-1,bottom-2; motion=crawl; only=
while [ $# -gt 0 ]; do
  case "$1" in
    --seconds) seconds=$2; shift 2 ;;
    --empty-seconds) empty_seconds=$2; shift 2 ;;
    --cameras) cameras=$2; shift 2 ;;
    --motion) motion=$2; shift 2 ;;
    --only) only=$2; shift 2 ;;
    *) echo "record_sim_take.sh: unknown option $1" >&2; exit 2 ;;
  esac
done
here=$(cd "$(dirname "$0")" && pwd)
repo=$(cd "$here/../.." && pwd)
client="$build/client/swimcap-client"
[ -x "$client" ] || { echo "record_sim_take.sh: $client is not built" >&2; exit 1; }
mkdir -p "$out"
out=$(cd "$out" && pwd)
rig="$repo/deploy/rigs/pool6.yaml"
cp "$rig" "$out/rig.yaml"
IFS=, read -r -a cams <<<"$cameras"
lead=${SIM_TAKE_LEAD:-6}   # s from writing the config to the world epoch
late=${SIM_TAKE_LATE:-4}   # s the cameras may start after the epoch (pre-rendered beyond the take)

# Per camera: phase (ms) and frame-rate error (ppm), fixed so runs are repeatable; DV for
# the bottom cameras (the PAL DV path), raw yuv420p in Matroska for the lateral ones.
phase_of() { case "$1" in lat-1) echo 3.1;; lat-2) echo 17.9;; lat-3) echo 9.4;; lat-4) echo 33.0;;
                            bottom-1) echo 25.2;; bottom-2) echo 0.6;; *) echo 12.0;; esac; }
drift_of() { case "$1" in lat-1) echo 0;; lat-2) echo 40;; lat-3) echo -25;; lat-4) echo 15;;
                            bottom-1) echo -40;; bottom-2) echo 30;; *) echo 0;; esac; }

# node_config FILE TAKE_MOTION FRAMES EPOCH_NS TRUTH_DIR CAMERA...
node_config() {
  local file=$1 mot=$2 frames=$3 epoch=$4 truth=$5; shift 5
  {
    echo "[node]"
    echo "name = \"sim-node\""
    echo "output_root = \"$out/takes\""
    echo "reserve_mib = 64"
    echo "[recording]"
    echo "codec = \"rawvideo\""   # several FFV1 encoders do not keep up on two shared cores
    echo "sync_interval = \"1s\""
    for c in "$@"; do
      local fmt=yuv420p
      case "$c" in bottom-*) fmt=dv ;; esac
      cat <<TOML
[[cameras]]
name = "$c"
backend = "sim"
device = "$c"
pixel_format = "$fmt"
width = 720
height = 576
fps = 25
field_order = "bottom-first"
[cameras.options]
rig = "$rig"
motion = "$mot"
cache_dir = "$out/sim-cache"
prerender_frames = "$frames"
phase_ns = "$(python3 -c "print(int($(phase_of "$c") * 1e6))")"
drift_ppm = "$(drift_of "$c")"
TOML
      if [ "$epoch" != 0 ]; then echo "epoch_ns = \"$epoch\""; fi
      if [ -n "$truth" ]; then echo "ground_truth_dir = \"$truth\""; fi
    done
  } >"$file"
}

# short_cameras NAME SECONDS: the cameras of take NAME that wrote fewer frames than SECONDS
# of video at 25 fps holds ("camera:written" each; nothing when every camera has enough).
short_cameras() {
  python3 - "$out/takes/$1/sim-node" "$2" "${cams[@]}" <<'PY'
import csv, math, os, sys
folder, secs, cams = sys.argv[1], float(sys.argv[2]), sys.argv[3:]
need = math.floor(secs * 25)
for c in cams:
    path = os.path.join(folder, c + ".frames.csv")
    n = 0
    if os.path.exists(path):
        with open(path) as f:
            n = sum(1 for r in csv.DictReader(f) if r.get("status") == "written")
    if n < need:
        print(f"{c}:{n}/{need}", end=" ")
PY
}

# take NAME MOTION SECONDS: records it; a take where a camera wrote fewer frames than the
# take's duration holds (the sim camera started too late on a loaded machine: it reads the
# pre-rendered cache after opening and waits for the world epoch) is recorded once more
# with twice the lead, saying so on stderr; a second short take fails.
take() {
  local name=$1 secs=$3 attempt
  for attempt in 1 2; do
    take_once "$@"
    local short; short=$(short_cameras "$name" "$secs")
    [ -n "$short" ] || return 0
    if [ "$attempt" = 1 ]; then
      echo "record_sim_take.sh: take $name: camera(s) wrote too few frames (written/needed: $short) -" \
           "the sim recording stalled (machine loaded?); recording it once more with a $(python3 -c "print($lead * 2)") s lead (was $lead s)" >&2
      lead=$(python3 -c "print($lead * 2)")
    else
      echo "record_sim_take.sh: take $name: camera(s) wrote too few frames again (written/needed: $short);" \
           "see $out/record-$name.log" >&2
      exit 1
    fi
  done
}

take_once() {
  local name=$1 mot=$2 secs=$3
  local frames; frames=$(python3 -c "import math; print(math.ceil(($secs + $late) * 25))")
  local truth=""
  if [ "$mot" != none ]; then truth="$out/truth"; fi
  rm -rf "$out/takes/$name"
  # 1. pre-render every camera into the cache, two processes at a time (one per core);
  #    the cache key does not contain the epoch, so the real take below reuses it.
  local pids=() i=0
  for c in "${cams[@]}"; do
    node_config "$out/prerender-$c.toml" "$mot" "$frames" 0 "" "$c"
    "$client" record --config "$out/prerender-$c.toml" --take "prerender-$name-$c" --seconds 0.05 \
      >"$out/prerender-$name-$c.log" 2>&1 &
    pids+=($!); i=$((i + 1))
    if [ $((i % 2)) = 0 ]; then wait "${pids[@]}"; pids=(); fi
  done
  [ ${#pids[@]} = 0 ] || wait "${pids[@]}"
  rm -rf "$out"/takes/prerender-*
  # 2. the take: one world epoch for every camera, $lead s from now, and the recording
  #    $lead s longer than the take: the cameras open (reading the cache) and start before
  #    the epoch and wait for it. Should they start up to $late s after it, the frames
  #    already past are skipped and the cache still covers the take.
  local epoch; epoch=$(python3 -c "import time; print(time.monotonic_ns() + int($lead * 1e9))")
  node_config "$out/node-$name.toml" "$mot" "$frames" "$epoch" "$truth" "${cams[@]}"
  if [ -n "$truth" ]; then rm -rf "$truth"; mkdir -p "$truth"; fi
  "$client" record --config "$out/node-$name.toml" --take "$name" --seconds "$(python3 -c "print($secs + $lead)")" \
    >"$out/record-$name.log" 2>&1 \
    || { echo "record_sim_take.sh: recording $name failed:" >&2; tail -n 20 "$out/record-$name.log" >&2; exit 1; }
}

if [ "$only" != swim ]; then take empty none "$empty_seconds"; fi
if [ "$only" != empty ]; then take swim "$motion" "$seconds"; fi
echo "record_sim_take.sh: ${only:-empty and swim} take(s) in $out/takes/ (${#cams[@]} cameras), truth $out/truth"
