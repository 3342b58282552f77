#!/usr/bin/env bash
# End-to-end test of swimcap-sim: renders small takes and checks every ground-truth file,
# the DV stream through ffprobe, the rig writer, and that bad input is named.
# Usage: sim_cli_test.sh <swimcap-sim binary>
set -euo pipefail
sim=$1
src=${SWIMCAP_SOURCE_DIR:-$(cd "$(dirname "$0")/../../.." && pwd)}
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }

# Gait lab, two cameras, 3 progressive mono8 frames.
"$sim" render --rig gaitlab8 --cameras gait-1,gait-5 --motion gait --format mono8 --fps 25 \
  --seconds 0.12 --edge-samples 2 --preview-every 1 --out "$out/gait" >/dev/null
for f in rig.yaml fields.csv poses.csv segments.csv faults.json take.json contact_sheet.png gait-1.gray gait-5.gray; do
  [ -s "$out/gait/$f" ] || fail "gait: $f missing or empty"
done
[ "$(stat -c %s "$out/gait/gait-1.gray")" -eq $((3 * 640 * 480)) ] || fail "gait-1.gray is not 3 frames of 640x480"
[ "$(ls "$out/gait/silhouettes/gait-5" | wc -l)" -eq 3 ] || fail "gait: expected 3 silhouettes"
[ "$(ls "$out/gait/preview/gait-1" | wc -l)" -eq 3 ] || fail "gait: expected 3 previews"
[ "$(wc -l < "$out/gait/fields.csv")" -eq 7 ] || fail "gait: fields.csv should have 6 rows (2 cameras x 3 frames)"
grep -q ',frame,0,40000000$' "$out/gait/fields.csv" || fail "gait: frame 1 not at 40 ms"
grep -q ',right_knee,' "$out/gait/poses.csv" || fail "gait: no right_knee joint centre"
grep -q '^0,pelvis,' "$out/gait/segments.csv" || fail "gait: no pelvis pose at t=0"
grep -q 'gait-5' "$out/gait/rig.yaml" || fail "gait: rig.yaml lacks gait-5"
grep -q 'gait-2' "$out/gait/rig.yaml" && fail "gait: rig.yaml should hold only the rendered cameras"

# Pool, one bottom camera, 2 PAL DV frames: fields 20 ms apart, bottom first.
"$sim" render --rig "$src/deploy/rigs/pool6.yaml" --cameras bottom-1 --motion crawl --format dv \
  --seconds 0.08 --edge-samples 2 --preview-every 0 --out "$out/pool" >/dev/null
[ "$(stat -c %s "$out/pool/bottom-1.dv")" -eq 288000 ] || fail "pool: bottom-1.dv is not 2 DIF frames"
probe=$(ffprobe -v error -count_frames -show_entries stream=codec_name,width,height,nb_read_frames \
  -of default=nw=1 "$out/pool/bottom-1.dv" 2>/dev/null)
for want in codec_name=dvvideo width=720 height=576 nb_read_frames=2; do
  grep -qx "$want" <<<"$probe" || fail "pool: ffprobe lacks $want: $probe"
done
grep -qx 'bottom-1,1,bottom,1,40000000' "$out/pool/fields.csv" || fail "pool: frame 1 bottom field not at 40 ms"
grep -qx 'bottom-1,1,top,0,60000000' "$out/pool/fields.csv" || fail "pool: frame 1 top field not at 60 ms"

# Calibration scene: board corners for every field instant (12 x 8 per instant).
"$sim" render --rig pool6 --cameras lat-1 --scene calibration --motion none --format mono8 \
  --seconds 0.04 --edge-samples 1 --preview-every 0 --out "$out/calib" >/dev/null
[ "$(wc -l < "$out/calib/board_corners.csv")" -eq $((1 + 2 * 96)) ] || fail "calib: expected 192 corner rows"

# The rig writer reproduces the committed rig file.
"$sim" rig --layout pool6 --out "$out/pool6.yaml" >/dev/null
cmp -s "$out/pool6.yaml" "$src/deploy/rigs/pool6.yaml" || fail "rig: pool6 layout differs from deploy/rigs/pool6.yaml"

# Bad input: exit status 2 and the culprit named.
set +e
msg=$("$sim" render --motion backstroke --out "$out/bad" 2>&1); rc=$?
[ $rc -eq 2 ] && grep -q backstroke <<<"$msg" || fail "bad motion: rc=$rc msg=$msg"
msg=$("$sim" render --rig "$out/nonexistent.yaml" --out "$out/bad" 2>&1); rc=$?
[ $rc -eq 2 ] && grep -q nonexistent.yaml <<<"$msg" || fail "bad rig: rc=$rc msg=$msg"
msg=$("$sim" render --cameras lat-9 --out "$out/bad" 2>&1); rc=$?
[ $rc -eq 2 ] && grep -q lat-9 <<<"$msg" || fail "bad camera: rc=$rc msg=$msg"
set -e
echo "sim_cli_test: all checks passed"
