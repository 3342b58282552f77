#!/usr/bin/env bash
# Runs every libFuzzer target of a fuzz build for a bounded time each.
# usage: tests/run_fuzzers.sh BUILD_DIR SECONDS_PER_TARGET
#   FUZZ_TARGETS="datagram console_ws" runs only those (names without fuzz_).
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
summary=()
for target in $(cat "$list"); do
  name=${target#fuzz_}
  if [ -n "${FUZZ_TARGETS:-}" ] && ! [[ " $FUZZ_TARGETS " == *" $name "* ]]; then continue; fi
  exe=$(find "$build_dir" -type f -name "$target" -perm -u+x | head -n1)
  [ -n "$exe" ] || { echo "run_fuzzers: $target not built" >&2; exit 1; }
  work=$(mktemp -d)
  if [ -d "$src_dir/tests/fuzz/corpus/$name" ]; then cp -r "$src_dir/tests/fuzz/corpus/$name/." "$work/"; fi
  dict=()
  [ -f "$src_dir/tests/fuzz/$name.dict" ] && dict=("-dict=$src_dir/tests/fuzz/$name.dict")
  echo "== fuzz $name for ${seconds}s"
  if ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1 \
     "$exe" "$work" "${dict[@]}" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 \
       -print_final_stats=1 -artifact_prefix="$artifacts/$name-" >"$artifacts/$name.log" 2>&1; then
    execs=$(grep -E 'stat::number_of_executed_units' "$artifacts/$name.log" | awk '{print $2}')
    cov=$(grep -oE 'cov: [0-9]+' "$artifacts/$name.log" | tail -n1 | awk '{print $2}')
    echo "   ok: $execs executions"
    summary+=("$(printf '%-22s %10s executions  cov %6s  seeds %3s' "$name" "$execs" "${cov:-?}" \
      "$(ls "$src_dir/tests/fuzz/corpus/$name" 2>/dev/null | wc -l)")")
  else
    echo "   FAILED: see $artifacts/$name.log" >&2
    tail -n 40 "$artifacts/$name.log" >&2
    failed=$((failed + 1))
  fi
  ran=$((ran + 1))
  rm -rf "$work"
done
[ "$ran" -gt 0 ] || { echo "run_fuzzers: no target matched FUZZ_TARGETS='${FUZZ_TARGETS:-}'" >&2; exit 1; }
for line in "${summary[@]}"; do echo "  $line"; done
echo "fuzz: $((ran - failed)) passed, $failed failed"
[ "$failed" -eq 0 ]
