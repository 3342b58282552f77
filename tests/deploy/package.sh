#!/usr/bin/env bash
# deploy/package: the install layout and the Debian package, end to end.
#  1. `cmake --install` into a DESTDIR; every file of the layout is where the units expect it.
#  2. systemd-analyze verify on the units with ExecStart pointing at the installed binaries.
#  3. `cpack -G DEB`: package metadata (Depends from dpkg-shlibdeps, maintainer scripts).
#  4. `dpkg-deb -x` into a temp root (never the real root) and run the binaries from there:
#     --help for each, and swimcap-server started for real, answering a TCP connect on its
#     node port, stopped by SIGTERM with exit status 0.
set -euo pipefail
src=${SWIMCAP_SOURCE_DIR:?}
build=${SWIMCAP_BINARY_DIR:?}
tmp=$(mktemp -d /tmp/swimcap-package.XXXXXX)
server_pid=
cleanup() { if [ -n "$server_pid" ]; then kill -9 "$server_pid" 2>/dev/null || true; fi; rm -rf "$tmp"; }
trap cleanup EXIT
fail() { echo "FAIL: $*"; exit 1; }

built=()
for p in swimcap-preflight swimcap-server swimcap-client swimcapctl swimcap-process swimcap-sim; do
  if [ -x "$(find "$build" -maxdepth 3 -type f -name "$p" -perm -u+x -print -quit)" ]; then built+=("$p"); fi
done
[ ${#built[@]} -gt 0 ] || { echo "SKIP: no daemon binaries built in $build (ninja swimcap-server ...)"; exit 77; }
echo "built programs: ${built[*]}"

# ---- 1. cmake --install ---------------------------------------------------------------------
DESTDIR=$tmp/dest cmake --install "$build" --prefix /usr --strip >"$tmp/install.log" 2>&1 || { cat "$tmp/install.log"; fail "cmake --install"; }
d=$tmp/dest/usr
for f in lib/systemd/system/swimcap-server.service lib/systemd/system/swimcap-client.service \
         lib/sysusers.d/swimcap.conf lib/sysctl.d/60-swimcap.conf lib/udev/rules.d/70-swimcap-cameras.rules \
         share/swimcap/config/node.example.toml share/swimcap/config/server.example.toml \
         share/swimcap/config/client.example.env share/swimcap/chrony/server.chrony.conf \
         share/swimcap/chrony/node.chrony.conf share/doc/swimcap/deployment.md; do
  [ -f "$d/$f" ] || fail "install lacks /usr/$f"
done
if [ -d "$src/server/web" ]; then
  [ -f "$d/share/swimcap/web/index.html" ] || fail "install lacks the console page /usr/share/swimcap/web/index.html"
  grep -q -- '--console-web-root /usr/share/swimcap/web' "$d/lib/systemd/system/swimcap-server.service" \
    || fail "server unit does not point the console at /usr/share/swimcap/web"
fi
for p in "${built[@]}"; do [ -x "$d/bin/$p" ] || fail "install lacks /usr/bin/$p"; done

# ---- 2. units verify against the installed binaries ----------------------------------------
"$src/tests/deploy/verify_units.sh" "$tmp/dest" || fail "units do not verify against the installed binaries"

# ---- 3. cpack -------------------------------------------------------------------------------
command -v dpkg-shlibdeps >/dev/null || { echo "SKIP: dpkg-shlibdeps missing (dpkg-dev)"; exit 77; }
(cd "$tmp" && cpack --config "$build/CPackConfig.cmake" -G DEB -B "$tmp/pkg" >"$tmp/cpack.log" 2>&1) \
  || { cat "$tmp/cpack.log"; fail "cpack -G DEB"; }
deb=$(find "$tmp/pkg" -maxdepth 1 -name 'swimcap_*.deb' -print -quit)
[ -n "$deb" ] || { cat "$tmp/cpack.log"; fail "no swimcap_*.deb produced"; }
echo "package: $(basename "$deb") ($(stat -c %s "$deb") bytes)"
info=$(dpkg-deb -I "$deb")
echo "$info" | grep -E '^ (Package|Version|Architecture|Depends):'
echo "$info" | grep -q '^ Package: swimcap$' || fail "package name"
depends=$(echo "$info" | sed -n 's/^ Depends: //p')
echo "$depends" | grep -q 'systemd' || fail "Depends lacks systemd"
# shlibdeps: the server links libc, libstdc++ and (console) OpenSSL, so those must be declared.
echo "$depends" | grep -q 'libc6' || fail "Depends lacks libc6 (dpkg-shlibdeps did not run)"
echo "$depends" | grep -q 'libstdc++6' || fail "Depends lacks libstdc++6"
contents=$(dpkg-deb -c "$deb")
for f in ./usr/lib/systemd/system/swimcap-server.service ./usr/lib/udev/rules.d/70-swimcap-cameras.rules \
         ./usr/lib/sysctl.d/60-swimcap.conf ./usr/share/doc/swimcap/deployment.md; do
  grep -qF -- "$f" <<<"$contents" || fail ".deb lacks $f"
done
dpkg-deb -e "$deb" "$tmp/control"
[ -x "$tmp/control/postinst" ] || fail ".deb lacks an executable postinst"
sh -n "$tmp/control/postinst" || fail "postinst is not valid sh"

# ---- 4. unpack into a temp root and run from the installed paths ----------------------------
root=$tmp/root
dpkg-deb -x "$deb" "$root"
for p in "${built[@]}"; do
  [ -x "$root/usr/bin/$p" ] || fail ".deb lacks /usr/bin/$p"
  "$root/usr/bin/$p" --help >"$tmp/help.txt" 2>&1 || fail "$p --help exited $?: $(head -3 "$tmp/help.txt")"
  grep -qi 'usage\|options' "$tmp/help.txt" || fail "$p --help printed no usage"
  ldd "$root/usr/bin/$p" | grep -q 'not found' && fail "$p has unresolved libraries: $(ldd "$root/usr/bin/$p" | grep 'not found')"
  # Shipped stripped (CPACK_STRIP_FILES): the build tree's debug sections are 50-200 MB a program.
  readelf -S "$root/usr/bin/$p" | grep -q '\.debug_' && fail "$p is not stripped in the .deb"
  echo "ok: /usr/bin/$p --help"
done

if [[ " ${built[*]} " == *" swimcap-preflight "* ]]; then
  # A real run from the installed path: a healthy folder passes, a closed server port fails.
  mkdir -p "$tmp/pf"
  "$root/usr/bin/swimcap-preflight" --data-root "$tmp/pf" --write-test-mib 2 >"$tmp/pf.log" 2>&1 \
    || { cat "$tmp/pf.log"; fail "installed swimcap-preflight failed on a healthy folder"; }
  status=0
  "$root/usr/bin/swimcap-preflight" --data-root "$tmp/pf" --write-test-mib 0 --server 127.0.0.1:1 \
    --connect-timeout-ms 500 >"$tmp/pf.log" 2>&1 || status=$?
  [ "$status" -eq 1 ] && grep -q '^FAIL server:' "$tmp/pf.log" || { cat "$tmp/pf.log"; fail "installed swimcap-preflight did not report the closed port"; }
  echo "ok: installed swimcap-preflight ran (healthy: pass, closed server port: FAIL server)"
fi

if [[ " ${built[*]} " == *" swimcap-server "* ]]; then
  mkdir -p "$tmp/run"
  sed -e "s#/var/lib/swimcap/server#$tmp/run/server#" -e "s#/var/lib/swimcap/takes#$tmp/run/takes#" \
    "$root/usr/share/swimcap/config/server.example.toml" >"$tmp/server.toml"
  "$root/usr/bin/swimcap-server" --config "$tmp/server.toml" --bind 127.0.0.1 --node-port 0 --clock-port 0 \
    --control-port 0 --trigger-target 127.0.0.1:9 --console-web-root "$root/usr/share/swimcap/web" \
    >"$tmp/server.log" 2>&1 &
  server_pid=$!
  port=
  for _ in $(seq 1 100); do
    port=$(sed -n 's/.*nodes tcp:\([0-9]*\).*/\1/p' "$tmp/server.log" | head -1)
    [ -n "$port" ] && break
    kill -0 "$server_pid" 2>/dev/null || { cat "$tmp/server.log"; fail "installed swimcap-server exited early"; }
    sleep 0.1
  done
  [ -n "$port" ] || { cat "$tmp/server.log"; fail "installed swimcap-server did not report its port in 10 s"; }
  exec 3<>"/dev/tcp/127.0.0.1/$port" || fail "installed swimcap-server does not accept on tcp:$port"
  exec 3>&-
  kill -TERM "$server_pid"
  status=0; wait "$server_pid" || status=$?
  server_pid=
  [ "$status" -eq 0 ] || { cat "$tmp/server.log"; fail "swimcap-server exit status $status after SIGTERM"; }
  echo "ok: installed swimcap-server answered on tcp:$port and stopped cleanly"
fi
echo "PASS: install layout, units, .deb ($(basename "$deb")) and installed binaries"
