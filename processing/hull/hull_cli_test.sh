#!/usr/bin/env bash
# End to end: swimcap-sim renders a 2-frame crawl take (true silhouettes), swimcap-process
# hull turns it into PLY meshes + hull.csv; then bad input (wrong size, missing file) must
# fail with the file named. Usage: hull_cli_test.sh <swimcap-sim> <swimcap-process>
set -euo pipefail
sim=$1 process=$2
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
"$sim" render --rig "$SWIMCAP_SOURCE_DIR/deploy/rigs/pool6.yaml" --motion crawl --seconds 0.08 --format mono8 \
  --preview-every 1000 --out "$dir/take" > /dev/null
"$process" hull --take "$dir/take" --out "$dir/hulls" --voxel 0.03 2> "$dir/log"
n_ply=$(ls "$dir"/hulls/frame_*[0-9].ply | wc -l)
[ "$n_ply" = 2 ] || { echo "FAIL: expected 2 meshes, got $n_ply"; exit 1; }
[ -s "$dir/hulls/frame_000000.points.ply" ] || { echo "FAIL: no point set"; exit 1; }
head -c 40 "$dir/hulls/frame_000000.ply" | grep -q "format binary_little_endian" || { echo "FAIL: not binary PLY"; exit 1; }
[ "$(wc -l < "$dir/hulls/hull.csv")" = 3 ] || { echo "FAIL: hull.csv rows"; cat "$dir/hulls/hull.csv"; exit 1; }
awk -F, 'NR > 1 && ($2 < 500 || $4 < 100) { bad = 1 } END { exit bad }' "$dir/hulls/hull.csv" ||
  { echo "FAIL: hull too small"; cat "$dir/hulls/hull.csv"; exit 1; }
echo "hull.csv:"; cat "$dir/hulls/hull.csv"
# The footprint rule keeps at least the centre rule's voxels; an unknown rule is refused.
"$process" hull --take "$dir/take" --out "$dir/hulls-fp" --voxel 0.03 --rule footprint 2> "$dir/log"
paste -d, "$dir/hulls/hull.csv" "$dir/hulls-fp/hull.csv" | awk -F, -v n="$(head -1 "$dir/hulls/hull.csv" | tr , '\n' | wc -l)" \
  'NR > 1 && $(n + 2) < $2 { bad = 1 } END { exit bad }' || { echo "FAIL: footprint hull smaller"; exit 1; }
if "$process" hull --take "$dir/take" --out "$dir/bad" --rule nearest 2> "$dir/err"; then echo "FAIL: bad rule accepted"; exit 1; fi
grep -q -- "--rule" "$dir/err" || { echo "FAIL: rule message"; cat "$dir/err"; exit 1; }
# Wrong size: a half-height silhouette for one camera.
cam=$(ls "$dir/take/silhouettes" | head -1)
python3 - "$dir/take/silhouettes/$cam/frame_000001.png" <<'PY'
import struct, sys, zlib
w, h = 720, 288
raw = b"".join(b"\0" + b"\0" * w for _ in range(h))
def chunk(t, d): return struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d) & 0xffffffff)
png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 0, 0, 0, 0)) + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b"")
open(sys.argv[1], "wb").write(png)
PY
if "$process" hull --take "$dir/take" --out "$dir/bad" --voxel 0.03 2> "$dir/err"; then echo "FAIL: wrong size accepted"; exit 1; fi
grep -q "$cam/frame_000001.png: size: image is 720x288" "$dir/err" || { echo "FAIL: message"; cat "$dir/err"; exit 1; }
rm "$dir/take/silhouettes/$cam/frame_000001.png"
if "$process" hull --take "$dir/take" --out "$dir/bad" --voxel 0.03 2> "$dir/err"; then echo "FAIL: missing file accepted"; exit 1; fi
grep -q "frame_000001.png: camera $cam: silhouette file missing" "$dir/err" || { echo "FAIL: message"; cat "$dir/err"; exit 1; }
echo "hull CLI: PASS"
