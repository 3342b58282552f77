#!/bin/bash
# swimcap-process segment end to end: an empty noisy scene and the same scene with a dark
# 80x60 box moving across, both made by ffmpeg (FFV1 in Matroska, lossless); the
# silhouettes must be PNG files of the input size and the areas within 5 % of the box.
set -euo pipefail
tool="$1"
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
bg="color=c=0x3070a0:size=320x240:rate=25,noise=alls=4:allf=t"
ffmpeg -v error -f lavfi -i "$bg" -frames:v 30 -c:v ffv1 "$dir/empty.mkv"
ffmpeg -v error -f lavfi -i "$bg" -f lavfi -i "color=c=0x202020:size=80x60:rate=25" \
  -filter_complex "[0][1]overlay=x='40+8*n':y=90" -frames:v 10 -c:v ffv1 "$dir/swim.mkv"
"$tool" segment --empty "$dir/empty.mkv" --input "$dir/swim.mkv" --output "$dir/out" --camera lat-1 2>/dev/null
test "$(ls "$dir/out"/lat-1_*.png | wc -l)" -eq 10
head -1 "$dir/out/lat-1.area.csv" | grep -qx 'frame,area_px'
awk -F, 'NR > 1 { n++; if ($2 < 4560 || $2 > 5040) { print "frame " $1 ": area " $2 " not within 5 % of 4800"; bad = 1 } }
         END { if (n != 10) { print "expected 10 area lines, got " n; bad = 1 } exit bad }' "$dir/out/lat-1.area.csv"
file "$dir/out/lat-1_000000.png" | grep -q 'PNG image data, 320 x 240, 8-bit grayscale'
# Bad input is named.
if "$tool" segment --empty "$dir/nothing.mkv" --input "$dir/swim.mkv" --output "$dir/o2" 2>"$dir/err"; then
  echo "missing --empty accepted"; exit 1
fi
grep -q "nothing.mkv: no such file" "$dir/err"
if "$tool" segment --empty "$dir/empty.mkv" --input "$dir/swim.mkv" --output "$dir/o3" --mode top 2>"$dir/err"; then
  echo "bad --mode accepted"; exit 1
fi
grep -q "option mode" "$dir/err"
echo "segment CLI OK"
