#!/usr/bin/env bash
# End-to-end CLI: `swimcap-process model fit` on the exact outer surface of a 1.70 m
# humanoid standing in the anatomical pose (swimcap-body-export --samples: points with
# normals, no excess at all) writes a joints file whose height is the subject's; an empty
# PLY and an unknown pose fail with exit 1 and one line naming the file or option; then
# `swimcap-process track --model` accepts the fitted file.
set -euo pipefail
export_exe="$1"
process="$2"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
"$export_exe" --motion rest --height 1.70 --samples "$work/standing.ply" --density 3000
"$process" model fit --hull "$work/standing.ply" --pose anatomical --out "$work/model.json" | tee "$work/fit.txt"
grep -q '"format": "swimcap-body-model"' "$work/model.json"
height=$(sed -n 's/^  height \([0-9.]*\) m.*/\1/p' "$work/fit.txt")
awk -v h="$height" 'BEGIN { if (h < 1.69 || h > 1.71) { print "fitted height " h " m, expected 1.70 +- 0.01"; exit 1 } }'
echo "fitted height $height m (truth 1.70)"

# Bad input: exit 1, the file named.
: > "$work/empty.ply"
if "$process" model fit --hull "$work/empty.ply" --out "$work/x.json" 2> "$work/err.txt"; then
  echo "empty PLY accepted"; exit 1
fi
grep -q "empty.ply" "$work/err.txt" || { cat "$work/err.txt"; exit 1; }
if "$process" model fit --hull "$work/standing.ply" --pose star --out "$work/x.json" 2> "$work/err.txt"; then
  echo "unknown pose accepted"; exit 1
fi
grep -q "option pose: unknown reference pose 'star'" "$work/err.txt" || { cat "$work/err.txt"; exit 1; }
test ! -e "$work/x.json"

# The fitted model as the tracking model (one frame: the same surface).
mkdir -p "$work/hulls"
cp "$work/standing.ply" "$work/hulls/frame_000000.points.ply"
"$process" track --hulls "$work/hulls" --out "$work/track" --model "$work/model.json" --chain gait --workers 1
grep -q '"height"' "$work/track/model.json"
echo "model fit CLI: ok"
