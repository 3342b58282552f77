#!/usr/bin/env bash
# `make demo` entry point for the networked session: one server and three simulated capture
# nodes (network namespaces when run as root, loopback ports otherwise, said plainly),
# one 4 s scheduled take, then per node: injected clock, estimated offset error,
# uncertainty, start error, timestamp error, frames on the wrong side of T0/T1, drops.
#   tests/net/demo_session.sh [build_dir]   (default build/release)
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
exec "$here/session_test.sh" --mode demo --build "${1:-build/release}"
