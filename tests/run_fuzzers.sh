#!/usr/bin/env bash
# Runs every libFuzzer target of a fuzz build for a bounded time each.
# usage: tests/run_fuzzers.sh BUILD_DIR SECONDS_PER_TARGET
# Seeds come from tests/fuzz/corpus/<target>/ (checked in); the working corpus is a
# temporary copy so a run never rewrites the repository. Fails on the first crash, leak,
# sanitizer report or timeout, leaving the reproducer in BUILD_DIR/fuzz-artifacts/.
set -euo pipefail
build_dir=${1:?build dir}
seconds=${2:?seconds per target}
src_dir=$(cd "$(dirname "$0")/.." && pwd)
list="$build_dir/fuzzers.txt"
[ -f "$list" ] || { echo "run_fuzzers: $list not found (configure the fuzz preset first)" >&2; exit 1; }
artifacts="$build_dir/fuzz-artifacts"
mkdir -p "$artifacts"
failed=0
ran=0
for target in $(cat "$list"); do
  exe=$(find "$build_dir" -type f -name "$target" -perm -u+x | head -n1)
  [ -n "$exe" ] || { echo "run_fuzzers: $target not built" >&2; exit 1; }
  name=${target#fuzz_}
  work=$(mktemp -d)
  if [ -d "$src_dir/tests/fuzz/corpus/$name" ]; then cp -r "$src_dir/tests/fuzz/corpus/$name/." "$work/"; fi
  dict=()
  [ -f "$src_dir/tests/fuzz/$name.dict" ] && dict=("-dict=$src_dir/tests/fuzz/$name.dict")
  echo "== fuzz $name for ${seconds}s"
  if ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1 \
     "$exe" "$work" "${dict[@]}" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 \
       -print_final_stats=1 -artifact_prefix="$artifacts/$name-" >"$artifacts/$name.log" 2>&1; then
    echo "   ok: $(grep -E 'stat::number_of_executed_units' "$artifacts/$name.log" | awk '{print $2}') executions"
  else
    echo "   FAILED: see $artifacts/$name.log" >&2
    tail -n 40 "$artifacts/$name.log" >&2
    failed=$((failed + 1))
  fi
  ran=$((ran + 1))
  rm -rf "$work"
done
echo "fuzz: $((ran - failed)) passed, $failed failed"
[ "$failed" -eq 0 ]
