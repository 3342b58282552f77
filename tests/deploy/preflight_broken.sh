#!/usr/bin/env bash
# deploy/preflight_broken: swimcap-preflight (the units' ExecStartPre, = `--check`) run against
# deliberately broken setups on the real machine; each must FAIL with its fix, and a healthy
# setup must pass.
#   tiny disk        a 4 MiB tmpfs as data root, 2 DV cameras for 30 min
#   no server        a closed loopback port
#   small rmem_max   212992 in /proc/sys/net/core/rmem_max: a network namespace if the kernel lets
#                    it be set there, else a private mount namespace with a file bound over it
#   missing camera   --v4l2 2 with one /dev/video node in a fake /dev
set -euo pipefail
build=${SWIMCAP_BINARY_DIR:?}
pf=$build/common/preflight/swimcap-preflight
[ -x "$pf" ] || { echo "FAIL: $pf not built (ninja swimcap-preflight)"; exit 1; }
tmp=$(mktemp -d /tmp/swimcap-preflight.XXXXXX)
ns=swimcap-pf-$$
listener=
mounted=
cleanup() {
  if [ -n "$listener" ]; then kill "$listener" 2>/dev/null || true; fi
  if [ -n "$mounted" ]; then umount "$tmp/tiny" 2>/dev/null || true; fi
  ip netns del "$ns" 2>/dev/null || true
  rm -rf "$tmp"
}
trap cleanup EXIT
fail() { echo "FAIL: $*"; exit 1; }
skips=0

# expect <name> <exit status> <regex> -- <preflight args>
expect() {
  local name=$1 want=$2 pattern=$3; shift 4
  local status=0
  "$@" >"$tmp/out" 2>&1 || status=$?
  sed "s/^/  [$name] /" "$tmp/out"
  [ "$status" -eq "$want" ] || fail "$name: exit status $status, expected $want"
  grep -Eq "$pattern" "$tmp/out" || fail "$name: output lacks /$pattern/"
  echo "ok: $name"
}

mkdir -p "$tmp/root" "$tmp/dev"
echo 33554432 >"$tmp/rmem-ok"
common=(--write-test-mib 4 --reserve-mib 1 --take-minutes 1 --rmem-max-path "$tmp/rmem-ok")

# A listening loopback port stands in for a reachable server.
python3 -c 'import socket,sys,time
s=socket.socket(); s.bind(("127.0.0.1",0)); s.listen(8); print(s.getsockname()[1], flush=True)
time.sleep(120)' >"$tmp/port" &
listener=$!
for _ in $(seq 1 50); do [ -s "$tmp/port" ] && break; sleep 0.1; done
port=$(cat "$tmp/port"); [ -n "$port" ] || fail "listener did not start"
closed=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')

# ---- healthy: everything ok (the clock may only warn) ----------------------------------------
expect healthy 0 '0 failed' -- "$pf" --data-root "$tmp/root" --server "127.0.0.1:$port" --dv-cameras 1 "${common[@]}"

# ---- unreachable server ---------------------------------------------------------------------
expect no-server 1 "FAIL server: cannot reach swimcap-server at 127.0.0.1:$closed.*" -- \
  "$pf" --data-root "$tmp/root" --server "127.0.0.1:$closed" --connect-timeout-ms 500 "${common[@]}"
grep -q 'fix: is the server laptop on' "$tmp/out" || fail "no-server: no fix printed"

# ---- missing camera -------------------------------------------------------------------------
touch "$tmp/dev/video0"
expect missing-camera 1 'FAIL cameras: 1 of 2 configured camera\(s\) found; missing: 1 V4L2' -- \
  "$pf" --data-root "$tmp/root" --v4l2 2 --dev-dir "$tmp/dev" "${common[@]}"

# ---- bad flags ------------------------------------------------------------------------------
expect bad-flag 2 'take-minutes' -- "$pf" --take-minutes 0

if [ "$(id -u)" -ne 0 ]; then
  echo "SKIP: tiny tmpfs and rmem_max setups need root (mount, namespaces)"
  exit 77
fi

# ---- tiny disk: 4 MiB tmpfs as data root ----------------------------------------------------
mkdir -p "$tmp/tiny"
mount -t tmpfs -o size=4m,nosuid,nodev tmpfs "$tmp/tiny"; mounted=1
expect tiny-disk 1 "FAIL disk-space: $tmp/tiny: 0.00 GiB free" -- \
  "$pf" --data-root "$tmp/tiny" --dv-cameras 2 --take-minutes 30 --reserve-mib 1 --write-test-mib 8 \
  --rmem-max-path "$tmp/rmem-ok"
grep -q 'FAIL disk-speed: data root .*No space left on device' "$tmp/out" || fail "tiny-disk: write test did not report ENOSPC"
[ -z "$(ls -A "$tmp/tiny")" ] || fail "tiny-disk: the write test left a file behind"
umount "$tmp/tiny"; mounted=

# ---- small rmem_max -------------------------------------------------------------------------
rmem_args=(--data-root "$tmp/root" --gige 2 --write-test-mib 0 --take-minutes 1 --reserve-mib 1)
if ip netns add "$ns" 2>/dev/null && ip netns exec "$ns" sysctl -w net.core.rmem_max=212992 >/dev/null 2>&1 &&
   [ "$(ip netns exec "$ns" cat /proc/sys/net/core/rmem_max)" = 212992 ]; then
  expect small-rmem-netns 1 'FAIL socket-buffer: net.core.rmem_max = 212992' -- \
    ip netns exec "$ns" "$pf" "${rmem_args[@]}"
else
  echo "SKIP(part): net.core.rmem_max cannot be set inside a network namespace on this kernel ($(uname -r));"
  echo "            using a private mount namespace with a file bound over /proc/sys/net/core/rmem_max"
  skips=$((skips + 1))
  echo 212992 >"$tmp/rmem-small"
  expect small-rmem-mountns 1 'FAIL socket-buffer: net.core.rmem_max = 212992 bytes, below the 4194304' -- \
    unshare -m --propagation private sh -c 'mount --bind "$1" /proc/sys/net/core/rmem_max && shift && exec "$@"' \
    sh "$tmp/rmem-small" "$pf" "${rmem_args[@]}"
  grep -q 'fix: sysctl -w net.core.rmem_max=' "$tmp/out" || fail "small-rmem: no sysctl fix printed"
fi
[ "$(cat /proc/sys/net/core/rmem_max)" != 212992 ] || fail "the host's rmem_max was changed"
echo "PASS: preflight reports every broken setup with its fix ($skips part(s) replaced, see SKIP lines)"
