#!/usr/bin/env bash
# The camera tiles and the per-camera take log in a real headless Chromium, against the
# console over a scripted session (server/console/console_fake_session.cpp) whose counts and
# drops are known: n1/cam1 drops frames while recording (red tile, alert naming the camera,
# the count and the reasons), n2/cam0 dropped frames before (amber), n1/cam0 is clean.
#   tests/console/tiles_test.sh [build_dir]   (CTest: console/tiles)
#   SWIMCAP_CONSOLE_SCREENSHOTS=docs/img  also writes console_drops.png there.
# Exit 77 (CTest SKIP) when chromium, node or node_modules/playwright-core is missing.
set -euo pipefail
HERE=$(cd "$(dirname "$0")" && pwd)
SRC=${SWIMCAP_SOURCE_DIR:-$(cd "$HERE/../.." && pwd)}
BUILD=${1:-${SWIMCAP_BINARY_DIR:-$SRC/build/release}}
CHROMIUM=${CHROMIUM:-/usr/bin/chromium}
if [ ! -x "$CHROMIUM" ]; then echo "SKIP: $CHROMIUM not installed (apt-get install chromium)"; exit 77; fi
if [ ! -d "$SRC/node_modules/playwright-core" ]; then
  echo "SKIP: $SRC/node_modules/playwright-core missing (run: npm ci --prefix $SRC)"; exit 77
fi
command -v node >/dev/null || { echo "SKIP: node not installed"; exit 77; }
FAKE=$BUILD/server/console/console_fake_session
[ -x "$FAKE" ] || { echo "FAIL: $FAKE not built" >&2; exit 1; }

WORK=$(mktemp -d /tmp/swimcap-tiles.XXXXXX)
PID=
cleanup() {
  local rc=$?
  if [ -n "$PID" ]; then kill -TERM "$PID" 2>/dev/null || true; wait "$PID" 2>/dev/null || true; fi
  if [ "$rc" -ne 0 ] && [ "$rc" -ne 77 ]; then echo "---- logs ($WORK)"; tail -n 20 "$WORK"/*.log 2>/dev/null || true; fi
  rm -rf "$WORK"
  exit "$rc"
}
trap cleanup EXIT

# A real JPEG thumbnail (FFmpeg's test card) for the tiles while recording.
ffmpeg -v error -f lavfi -i testsrc=size=320x240:rate=1 -frames:v 1 "$WORK/thumb.jpg"
TOKEN=$(od -An -tx1 -N12 /dev/urandom | tr -d ' \n')
"$FAKE" --token "$TOKEN" --web-root "$SRC/server/web" --jpeg "$WORK/thumb.jpg" >"$WORK/fake.log" 2>&1 &
PID=$!
PORT=
for _ in $(seq 100); do
  PORT=$(sed -n 's/^console listening on 127.0.0.1:\([0-9]*\)$/\1/p' "$WORK/fake.log")
  [ -n "$PORT" ] && break
  sleep 0.1
done
[ -n "$PORT" ] || { echo "FAIL: console_fake_session did not start"; exit 1; }

mkdir -p "$WORK/shots"
set +e
URL="http://127.0.0.1:$PORT/" TOKEN="$TOKEN" SHOTS="$WORK/shots" CHROMIUM="$CHROMIUM" \
  PLAYWRIGHT_CORE="$SRC/node_modules/playwright-core" node "$HERE/tiles_test.js" >"$WORK/browser.out" 2>"$WORK/browser.log"
rc=$?
set -e
cat "$WORK/browser.out"
if [ "$rc" -ne 0 ]; then echo "FAIL: browser run (exit $rc)"; tail -n 30 "$WORK/browser.log"; exit 1; fi
if [ -n "${SWIMCAP_CONSOLE_SCREENSHOTS:-}" ]; then
  mkdir -p "$SWIMCAP_CONSOLE_SCREENSHOTS"
  cp "$WORK"/shots/console_*.png "$SWIMCAP_CONSOLE_SCREENSHOTS"/
  echo "screenshots -> $SWIMCAP_CONSOLE_SCREENSHOTS"
fi
echo "PASS: console/tiles"
