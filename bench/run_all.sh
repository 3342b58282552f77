#!/usr/bin/env bash
# Runs every benchmark in a release build. Each benchmark prints its figures as ratios
# against a baseline measured in the same run (see TESTING.md: absolute times wander).
set -euo pipefail
build_dir=${1:-build/release}
shopt -s nullglob
ran=0
for exe in "$build_dir"/bench/bench_*; do
  [ -x "$exe" ] || continue
  echo "================ $(basename "$exe")"
  "$exe"
  ran=$((ran + 1))
done
echo "bench: $ran benchmarks ran"
