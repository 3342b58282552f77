#!/usr/bin/env bash
# deploy/verify_units: `systemd-analyze verify` on deploy/systemd/*.service.
# systemd is not PID 1 here, so verify runs on copies whose ExecStart/ExecStartPre point at
# real executables: the binaries installed into a DESTDIR by `cmake --install` (argument 2),
# or /bin/true when a binary was not built. Any output from verify (unknown keys, bad values,
# missing binaries) fails the test; a deliberately broken copy must be reported, so the
# check itself is proven able to fail.
set -euo pipefail
src=${SWIMCAP_SOURCE_DIR:?}
destdir=${1:-}
command -v systemd-analyze >/dev/null || { echo "SKIP: systemd-analyze missing (apt-get install systemd)"; exit 77; }
tmp=$(mktemp -d /tmp/swimcap-verify.XXXXXX)
trap 'rm -rf "$tmp"' EXIT

for unit in "$src"/deploy/systemd/*.service; do
  name=$(basename "$unit")
  cp "$unit" "$tmp/$name"
  for bin in $(grep -o '/usr/bin/swimcap[a-z-]*' "$unit" | sort -u); do
    real=/bin/true
    if [ -n "$destdir" ] && [ -x "$destdir$bin" ]; then real="$destdir$bin"; fi
    sed -i "s#$bin\b#$real#g" "$tmp/$name"
    echo "verify $name: $bin -> $real"
  done
done

out=$(cd "$tmp" && systemd-analyze verify ./*.service 2>&1) || { echo "$out"; echo "FAIL: verify exit status"; exit 1; }
if [ -n "$out" ]; then echo "$out"; echo "FAIL: systemd-analyze verify printed diagnostics"; exit 1; fi

# Required properties the issue asks for, read back through systemd's own parser.
for name in swimcap-server.service swimcap-client.service; do
  for want in Type=notify Restart=on-failure NoNewPrivileges=yes ProtectSystem=strict PrivateTmp=yes \
              User=swimcap WatchdogSec= StartLimitBurst= StartLimitIntervalSec= ReadWritePaths=/var/lib/swimcap; do
    grep -q "^$want" "$tmp/$name" || { echo "FAIL: $name lacks $want"; exit 1; }
  done
done
grep -q '^SupplementaryGroups=.*video' "$tmp/swimcap-client.service" || { echo "FAIL: client not in group video"; exit 1; }

# Negative control: an unknown key and a missing binary must be reported.
sed -e 's#^Restart=on-failure#Restart=on-failure\nRestartt=always#' -e "s#^ExecStart=[^ ]*#ExecStart=$tmp/no-such-binary#" \
  "$tmp/swimcap-server.service" >"$tmp/broken.service"
bad=$(cd "$tmp" && systemd-analyze verify ./broken.service 2>&1 || true)
echo "$bad" | grep -q "Restartt" || { echo "FAIL: verify did not report the unknown key: $bad"; exit 1; }
echo "$bad" | grep -q "no-such-binary" || { echo "FAIL: verify did not report the missing binary: $bad"; exit 1; }
echo "PASS: units verify; broken copy rejected"
