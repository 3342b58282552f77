#!/usr/bin/env bash
# `make demo`: the whole product on simulated cameras, on this one machine.
#
#   1. The empty pool: the six pool6 cameras film the pool without the swimmer for a
#      second (one standalone capture node, `swimcap-client record`): the background the
#      silhouettes are cut against.
#   2. The networked session: a server and three capture nodes with two simulated PAL pool
#      cameras each (network namespaces as root, loopback ports otherwise — said plainly),
#      each node's clock given an offset and a drift; one scheduled take of the crawling
#      swimmer (deploy/demo/demo_session.sh), checked against the sim's truth
#      (tests/net/analyze_take.py).
#   3. `swimcap-process run` on the take: timing -> truth -> fields -> segment -> hull ->
#      track -> kinematics -> evaluate -> report.
#   4. The summary: per-node clock offset error, start skew, drops, silhouette IoU, hull
#      volume error, joint-centre RMSE against the ground truth, wall time per stage, and
#      the HTML report.
#
# usage: deploy/demo/demo.sh [BUILD_DIR]   (default build/release)
#   DEMO_SECONDS   length of the take (default 4)
# Everything is written under build/demo/ (kept for you to look at); the pre-render cache
# (build/demo/sim-cache) makes a second run quicker.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
repo=$(cd "$here/../.." && pwd)
build=$(cd "${1:-$repo/build/release}" && pwd)
out="$repo/build/demo"
seconds=${DEMO_SECONDS:-4}
process="$build/processing/swimcap-process"
for exe in "$build/client/swimcap-client" "$build/server/swimcap-server" "$build/server/swimcapctl" "$process"; do
  [ -x "$exe" ] || { echo "demo: $exe is not built (make demo builds it)" >&2; exit 1; }
done
mkdir -p "$out"
rm -rf "$out/empty" "$out/session" "$out/session.log" "$out/pipeline.toml" "$out/summary.json"
t_begin=$(date +%s.%N)
banner() { printf '\n==================== %s\n' "$*"; }
elapsed() { python3 -c "import sys; print(f'{float(sys.argv[2]) - float(sys.argv[1]):.0f}')" "$1" "$(date +%s.%N)"; }

# ---------------------------------------------------------------- 1. empty pool
banner "1/4 the empty pool: six simulated PAL cameras, 1 s, for the background models"
t=$(date +%s.%N)
SIM_TAKE_LEAD=3 SIM_TAKE_LATE=2 "$here/record_sim_take.sh" "$build" "$out/empty" --only empty --empty-seconds 0.8
echo "  empty take: $out/empty/takes/empty/sim-node  ($(elapsed "$t") s)"

# ---------------------------------------------------------------- 2. session
banner "2/4 the networked session: 1 server + 3 nodes x 2 pool cameras, injected clock offsets/drifts, ${seconds} s take"
t=$(date +%s.%N)
session_log="$out/session.log"
if ! "$here/demo_session.sh" "$build" "$out/session" --seconds "$seconds" --cache "$out/sim-cache" 2>&1 |
    tee "$session_log"; then
  echo "demo: the session take failed (see $session_log and $out/session/*.log)" >&2
  exit 1
fi
take=$(sed -n 's/^take folder: //p' "$session_log" | tail -n 1)
[ -d "$take" ] || { echo "demo: no take folder in the session output" >&2; exit 1; }
echo "  take: $take  ($(elapsed "$t") s)"

# ---------------------------------------------------------------- 3. processing
banner "3/4 swimcap-process run: the take to silhouettes, hulls, tracked joints and a report"
t=$(date +%s.%N)
cat >"$out/pipeline.toml" <<TOML
# written by deploy/demo/demo.sh (every key: deploy/config/pipeline.example.toml)
[take]
rig = "$repo/deploy/rigs/pool6.yaml"
empty = "$out/empty/takes/empty"
[timing]
field_interval = "40ms"
duration = "${seconds}s"
[truth]
dir = "$out/session/truth"
motion = "crawl"
iou_every = 10
[report]
title = "swimcap demo: simulated pool take, 3 nodes x 2 cameras"
TOML
# --keep-going: a failing stage does not stop the others; the report lists it.
run_status=0
"$process" run "$take" --pipeline "$out/pipeline.toml" --keep-going || run_status=$?
echo "  processed in $(elapsed "$t") s"

# ---------------------------------------------------------------- 4. summary
banner "4/4 summary (against the simulator's ground truth)"
python3 "$here/demo_summary.py" --take "$take" --session "$out/session/analysis.json" --json "$out/summary.json"
echo
echo "  report:        $take/processed/report/report.html"
echo "  take folder:   $take"
echo "  everything:    $out   (whole demo $(elapsed "$t_begin") s)"
echo "  the operator console on a live session: make demo-console (it prints the console URL, http://127.0.0.1:8080/ unless that port is taken, and its login token)"
if [ "$run_status" != 0 ]; then
  echo
  echo "demo: a processing stage failed (the error is printed above and in the report's summary)"
  exit "$run_status"
fi
