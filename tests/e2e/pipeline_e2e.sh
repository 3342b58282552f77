#!/usr/bin/env bash
# End-to-end test of `swimcap-process run` (CTest e2e/pipeline): a 1 s simulated pool take
# (4 of the 6 pool6 cameras, one node, plus an empty-pool take), processed in two parts
# (--frames) that are merged, then the whole pipeline; the summary figures must stay inside
# the tolerances of tests/e2e/tolerances.json against the simulator's ground truth
# (measured over runs: sync < 0.03 ms, IoU 0.96 mean / 0.90 worst, hull volume +45..+51 %
# with 4 views (field-native masks), joint-centre RMSE 13.7..32.3 mm over four runs on
# 2026-12-15, bound 100 mm: the tracker's path is sensitive to small changes of the hull).
# The recording is checked by record_sim_take.sh: a camera that wrote fewer frames than
# the take holds (the sim stalled under load) makes it record the take once more, saying
# so; a second short take fails. Also:
# a second run skips every stage (stage records), a whole run reproduces the merged parts'
# outputs byte for byte and a rerun with unchanged outputs reruns nothing downstream, the
# JSON progress lines parse, and a truncated media file fails naming the stage, the camera
# and the frame set.
#
#   pipeline_e2e.sh SWIMCAP_PROCESS BUILD_DIR
set -euo pipefail
process=$(cd "$(dirname "$1")" && pwd)/$(basename "$1")
build=$(cd "$2" && pwd)
here=$(cd "$(dirname "$0")" && pwd)
repo=$(cd "$here/../.." && pwd)
work=$(mktemp -d /tmp/swimcap-e2e.XXXXXX)
cleanup() { local rc=$?; if [ "$rc" -ne 0 ]; then echo "(kept $work)"; else rm -rf "$work"; fi; exit "$rc"; }
trap cleanup EXIT
fail() { echo "FAIL: $*"; exit 1; }

# 1. Record (pre-rendered into a cache that outlives the run: $build/e2e-sim-cache).
mkdir -p "$build/e2e-sim-cache" "$work/sim"
ln -s "$build/e2e-sim-cache" "$work/sim/sim-cache"
SIM_TAKE_LEAD=4 SIM_TAKE_LATE=2 "$repo/deploy/demo/record_sim_take.sh" "$build" "$work/sim" \
  --seconds 1 --empty-seconds 0.6 --cameras lat-1,lat-3,bottom-1,bottom-2
take=$work/sim/takes/swim
cat >"$work/pipeline.toml" <<TOML
[take]
rig = "$work/sim/rig.yaml"
empty = "$work/sim/takes/empty"
[timing]
duration = "1s"
[track]
init = "truth"
threads = 1     # reproducible figures (a 2-thread reduction order changes the ICP path)
[truth]
dir = "$work/sim/truth"
iou_every = 5
TOML

# 2. Two parts, merged; then the whole run must skip fields, segment and hull.
"$process" run "$take" --pipeline "$work/pipeline.toml" --frames 0:11 --quiet
"$process" run "$take" --pipeline "$work/pipeline.toml" --frames 12: --quiet
"$process" merge "$take"
[ ! -d "$take/processed/parts" ] || fail "merge left the parts"
"$process" run "$take" --pipeline "$work/pipeline.toml" --progress json >"$work/run1.jsonl"
python3 - "$work/run1.jsonl" <<'PY' || fail "first full run: progress lines"
import json, sys
events = [json.loads(l) for l in open(sys.argv[1])]
skipped = {e["stage"] for e in events if e["event"] == "stage_skip"}
done = {e["stage"] for e in events if e["event"] == "stage_done"}
assert {"timing", "truth", "fields", "segment", "hull"} <= skipped, ("merged stages not skipped", skipped)
assert {"track", "kinematics", "evaluate", "report"} <= done, done
assert events[0]["event"] == "plan" and events[-1]["event"] == "done", (events[0], events[-1])
assert any(e["event"] == "progress" and 0 <= e["overall"] <= 1 for e in events)
print("ok: merged parts skipped, later stages ran, JSON lines parse")
PY

# 3. A second run skips everything.
"$process" run "$take" --pipeline "$work/pipeline.toml" --progress json >"$work/run2.jsonl"
python3 - "$work/run2.jsonl" <<'PY' || fail "second run"
import json, sys
events = [json.loads(l) for l in open(sys.argv[1])]
assert not [e for e in events if e["event"] == "stage_done"], "a stage ran again"
assert len([e for e in events if e["event"] == "stage_skip"]) == 9
print("ok: an unchanged take is not processed again")
PY

# 4. Reproducible outputs: a whole run of the same take gives the same fields and masks
#    as the merged parts (byte for byte: the bob filter sees the same neighbours; hulls
#    differ at a part's first set, which carves the whole volume instead of the previous
#    hull's ROI); a hull rerun on unchanged masks gives the same outputs digest, so nothing
#    after it reruns (hull.csv and track.csv carry no wall times).
digest() { python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["outputs_digest"])' "$take/processed/$1/stage.json"; }
merged_fields=$(digest fields); merged_segment=$(digest segment)
"$process" run "$take" --pipeline "$work/pipeline.toml" --force --until hull --progress json >"$work/run3.jsonl"
python3 - "$work/run3.jsonl" <<'PY' || fail "forced run until hull"
import json, sys
events = [json.loads(l) for l in open(sys.argv[1])]
done = [e["stage"] for e in events if e["event"] == "stage_done"]
assert done == ["timing", "truth", "fields", "segment", "hull"], done
PY
[ "$(digest fields)" = "$merged_fields" ] || fail "fields of the whole run differ from the merged parts'"
[ "$(digest segment)" = "$merged_segment" ] || fail "masks of the whole run differ from the merged parts'"
"$process" run "$take" --pipeline "$work/pipeline.toml" --quiet  # track .. report on the whole run's hulls
whole_hull=$(digest hull)
rm "$take/processed/hull/stage.json"
"$process" run "$take" --pipeline "$work/pipeline.toml" --progress json >"$work/run4.jsonl"
[ "$(digest hull)" = "$whole_hull" ] || fail "a hull rerun on the same masks gave other outputs"
python3 - "$work/run4.jsonl" <<'PY' || fail "stages after a rerun with unchanged outputs ran again"
import json, sys
events = [json.loads(l) for l in open(sys.argv[1])]
done = [e["stage"] for e in events if e["event"] == "stage_done"]
assert done == ["hull"], ("only the hull should have run", done)
print("ok: a whole run gives the merged parts' fields and masks; a rerun with the same outputs reruns nothing after it")
PY

# The figures against the ground truth.
python3 "$repo/deploy/demo/demo_summary.py" --take "$take" --json "$work/summary.json" \
  --check "$here/tolerances.json" || fail "figures out of tolerance"
[ -s "$take/processed/report/report.html" ] || fail "no report"
python3 - "$take/processed/report/report.html" <<'PY' || fail "report"
import sys, re
html = open(sys.argv[1]).read()
assert html.count("<svg") >= 5, "plots missing"
assert "data:image/jpeg;base64," in html, "overlays missing"
assert not re.search(r'(src|href)="https?:', html), "the report must not fetch anything"
assert "<!--swimcap plot" not in html, "a plot's marker was not replaced by its SVG"
print("ok: self-contained report with", html.count("<svg"), "inline plots")
PY
# Without gnuplot (its plots run in parallel) the report stage fails saying what to install.
rm "$take/processed/report/stage.json"
if PATH=/nonexistent "$process" run "$take" --pipeline "$work/pipeline.toml" --quiet 2>"$work/no-gnuplot.err"; then
  fail "the report went through without gnuplot"
fi
grep -E "stage report: .*gnuplot not found \(install the Debian package gnuplot-nox\)" "$work/no-gnuplot.err" >/dev/null ||
  { cat "$work/no-gnuplot.err"; fail "the error does not say that gnuplot is missing"; }
echo "ok: $(head -1 "$work/no-gnuplot.err")"

# 5. A damaged recording: the failure names the stage, the camera and the frame set.
bad=$work/bad
mkdir -p "$bad"
cp -r "$take/sim-node" "$bad/"
python3 - "$bad/sim-node/lat-3.mkv" <<'PY'
import os, sys
p = sys.argv[1]; n = os.path.getsize(p)
with open(p, "r+b") as f: f.truncate(n // 6)  # inside the frames the 1 s of sets use (0..24 of ~75)
PY
if "$process" run "$bad" --pipeline "$work/pipeline.toml" --until segment --quiet 2>"$work/bad.err"; then
  fail "a truncated media file went through"
fi
grep -E "stage (fields|segment): camera lat-3: frame set [0-9]+: .*lat-3.mkv" "$work/bad.err" >/dev/null ||
  { cat "$work/bad.err"; fail "the error does not name stage, camera and frame set"; }
echo "ok: $(cat "$work/bad.err")"
echo "e2e/pipeline: all checks passed"
