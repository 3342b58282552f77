#!/usr/bin/env bash
# End-to-end: swimcap-body-export writes a mesh, joints file and samples that the
# independent Python PLY reader and Python's json module accept, with all 15 labels.
set -euo pipefail
exe="$SWIMCAP_BINARY_DIR/common/body/swimcap-body-export"
check="$SWIMCAP_SOURCE_DIR/common/body/ply_check.py"
command -v python3 >/dev/null || { echo "SKIP: python3 not installed"; exit 0; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
"$exe" --motion front_crawl --time-ms 350 --mesh "$work/crawl.ply" --joints "$work/crawl.json" \
       --samples "$work/samples.ply" --density 3000
"$exe" --motion gait --time-ms 500 --mesh "$work/gait.ply" --ascii
python3 - "$check" "$work" <<'PY'
import json, subprocess, sys
check, work = sys.argv[1], sys.argv[2]
def summary(name):
    out = subprocess.run([sys.executable, check, f"{work}/{name}"], check=True, capture_output=True, text=True)
    return json.loads(out.stdout)
crawl = summary("crawl.ply")
assert crawl["format"] == "binary_little_endian", crawl
assert sorted(map(int, crawl["labels"])) == list(range(15)), crawl["labels"]
assert crawl["faces"] > 1000 and crawl["corners"] == 3 * crawl["faces"], crawl
# The swimmer is under the water surface (z = 0) except for a recovering arm.
assert crawl["min"][2] < -0.4 and crawl["max"][2] < 0.5, crawl
gait = summary("gait.ply")
assert gait["format"] == "ascii" and abs(gait["min"][2]) < 1e-4, gait  # soles on the floor
samples = summary("samples.ply")
assert samples["faces"] == 0 and samples["has_normals"] and len(samples["labels"]) == 15, samples
model = json.load(open(f"{work}/crawl.json"))
assert model["format"] == "swimcap-body-model" and len(model["segments"]) == 15
assert [s["name"] for s in model["segments"]][:3] == ["pelvis", "torso", "head"]
print("body export ok:", crawl["vertices"], "mesh vertices,", samples["vertices"], "samples")
PY
# Bad input is reported, not crashed on.
if "$exe" --motion butterfly --mesh "$work/x.ply" 2>"$work/err"; then echo "accepted a bad motion" >&2; exit 1; fi
grep -q "unknown motion 'butterfly'" "$work/err"
if "$exe" --height 7 --mesh "$work/x.ply" 2>"$work/err"; then echo "accepted a bad height" >&2; exit 1; fi
grep -q "'height'" "$work/err"
