#!/usr/bin/env bash
# `make demo`: the product end to end on simulated cameras, on this one machine.
#
#   Part 1  one capture node, standalone: two simulated PAL underwater cameras (the crawl
#           swimmer, pre-rendered so they run in real time) and a real GigE Vision peer
#           (arv-fake-gv-camera-0.8 on 127.0.0.1) recorded for a few seconds; per camera:
#           frames written, drops by reason, the take folder; ffprobe re-reads every file.
#   Part 2  the networked session: a server and three nodes (network namespaces as root,
#           loopback ports otherwise — the script says which) with injected clock offsets
#           and drifts, one scheduled take; per node: offset error, uncertainty, start error,
#           timestamp error, frames on the wrong side of T0/T1, drops.
#   Part 3  the simulator's ground truth and a first processing stage on it.
#
# usage: deploy/demo/demo.sh [BUILD_DIR]      (default build/release)
# Everything is written under build/demo/ (kept for you to look at).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
repo=$(cd "$here/../.." && pwd)
build=$(cd "${1:-$repo/build/release}" && pwd)
out="$repo/build/demo"
seconds=${DEMO_SECONDS:-4}
rm -rf "$out"
mkdir -p "$out"
client="$build/client/swimcap-client"
sim="$build/capture/sim/swimcap-sim"
for exe in "$client" "$sim"; do
  [ -x "$exe" ] || { echo "demo: $exe is not built (run make build)" >&2; exit 1; }
done

pids=()
cleanup() { for p in "${pids[@]}"; do kill -KILL "$p" 2>/dev/null || true; wait "$p" 2>/dev/null || true; done; }
trap cleanup EXIT

banner() { printf '\n==================== %s\n' "$*"; }

# ---------------------------------------------------------------- part 1
banner "Part 1: one capture node, ${seconds} s take (2 simulated PAL cameras + fake GigE camera)"
frames=$(( (seconds + 2) * 25 ))
gige_block=""
if command -v arv-fake-gv-camera-0.8 >/dev/null 2>&1; then
  arv-fake-gv-camera-0.8 -i 127.0.0.1 >"$out/fake-gige.log" 2>&1 &
  pids+=($!)
  sleep 1
  gige_block=$(cat <<TOML

[[cameras]]
name = "gige0"
backend = "aravis"
pixel_format = "gray"
width = 512
height = 512
fps = 25
field_order = "progressive"
TOML
)
else
  echo "demo: arv-fake-gv-camera-0.8 not found (package aravis-tools): GigE camera left out"
fi
cat >"$out/node.toml" <<TOML
# make demo's capture node (see deploy/config/node.example.toml for every key)
[node]
name = "demo-node"
output_root = "$out/takes"
reserve_mib = 64

[recording]
codec = "ffv1"
sync_interval = "1s"

[[cameras]]
name = "lat-1"
backend = "sim"
pixel_format = "yuv420p"
width = 720
height = 576
fps = 25
field_order = "bottom-first"
[cameras.options]
rig = "$repo/deploy/rigs/pool6.yaml"
motion = "crawl"
cache_dir = "$out/sim-cache"
prerender_frames = "$frames"
ground_truth_dir = "$out/truth"

[[cameras]]
name = "bottom-1"
backend = "sim"
pixel_format = "dv"
width = 720
height = 576
fps = 25
field_order = "bottom-first"
[cameras.options]
rig = "$repo/deploy/rigs/pool6.yaml"
motion = "crawl"
cache_dir = "$out/sim-cache"
prerender_frames = "$frames"
ground_truth_dir = "$out/truth"
$gige_block
TOML
echo "pre-rendering ${frames} frames per simulated camera (cached in $out/sim-cache) ..."
"$client" record --config "$out/node.toml" --take demo-take --seconds "$seconds"
take="$out/takes/demo-take/demo-node"
echo
echo "independent check with ffprobe:"
for f in "$take"/*.mkv "$take"/*.dv; do
  [ -f "$f" ] || continue
  n=$(ffprobe -v error -count_packets -select_streams v:0 -show_entries stream=nb_read_packets -of csv=p=0 "$f")
  lines=$(( $(wc -l <"${f%.*}.frames.csv") - 1 ))
  printf '  %-14s ffprobe packets %-5s frames.csv lines %s\n' "$(basename "$f")" "$n" "$lines"
done
[ -n "${pids[*]}" ] && { kill -KILL "${pids[@]}" 2>/dev/null || true; wait 2>/dev/null || true; pids=(); }

# ---------------------------------------------------------------- part 2
banner "Part 2: networked session, 1 server + 3 nodes, scheduled start"
"$repo/tests/net/demo_session.sh" "$build"

# ---------------------------------------------------------------- part 3
banner "Part 3: simulator ground truth and silhouettes of the crawl swimmer (6 pool cameras)"
"$sim" render --rig "$repo/deploy/rigs/pool6.yaml" --motion crawl --seconds 0.4 --out "$out/sim-render" >"$out/sim-render.log" 2>&1
echo "  rendered 6 cameras x 10 frames with true calibration, poses and silhouettes: $out/sim-render"
echo "  contact sheet: $out/sim-render/contact_sheet.png"

banner "Demo finished"
echo "  take folder (part 1): $take"
echo "  everything:           $out"
echo "  not yet in the demo:  processing the take to hulls and kinematics in one command"
echo "                        (swimcap-process run — see README status)"
