#!/usr/bin/env bash
# Runs every libFuzzer target of a fuzz build for a bounded time each, then prints one
# summary line per target: executions, coverage when the seeds were loaded and at the end
# (new = what the run found beyond the seeds), corpus size, crashes, and the result.
# usage: tests/run_fuzzers.sh BUILD_DIR SECONDS_PER_TARGET
#   FUZZ_TARGETS="datagram console_ws" runs only those (names without fuzz_).
#   FUZZ_SEED=N fixes libFuzzer's random seed, so a run explores the same inputs in the
#   same order every time (`make check` uses one: CI must not pass or fail by luck; a
#   longer run with the same seed covers a shorter one's inputs). Unset, every run
#   explores differently (`make fuzz`).
# Seeds come from tests/fuzz/corpus/<target>/ (checked in); the working corpus is a
# temporary copy so a run never rewrites the repository. Every target runs even after one
# failed; a crash, leak, sanitizer report, timeout or out-of-memory fails the run, and
# the end of the output names each failed target, the saved input
# (BUILD_DIR/fuzz-artifacts/<target>-crash-...) and the command that reproduces it.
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
rows=()
failures=()
work=""
trap 'if [ -n "$work" ]; then rm -rf "$work"; fi' EXIT
for target in $(cat "$list"); do
  name=${target#fuzz_}
  if [ -n "${FUZZ_TARGETS:-}" ] && ! [[ " $FUZZ_TARGETS " == *" $name "* ]]; then continue; fi
  exe=$(find "$build_dir" -type f -name "$target" -perm -u+x | head -n1)
  [ -n "$exe" ] || { echo "run_fuzzers: $target not built" >&2; exit 1; }
  work=$(mktemp -d)
  if [ -d "$src_dir/tests/fuzz/corpus/$name" ]; then cp -r "$src_dir/tests/fuzz/corpus/$name/." "$work/"; fi
  seeds=$(find "$work" -type f | wc -l)
  dict=()
  for d in "$src_dir/tests/fuzz/$name.dict"; do [ -f "$d" ] && dict=("-dict=$d"); done
  log="$artifacts/$name.log"
  # Inputs saved by an earlier run of this target would be taken for this run's.
  rm -f "$artifacts/$name-"crash-* "$artifacts/$name-"leak-* "$artifacts/$name-"timeout-* "$artifacts/$name-"oom-*
  seed_arg=()
  [ -n "${FUZZ_SEED:-}" ] && seed_arg=("-seed=$FUZZ_SEED")
  echo "== fuzz $name for ${seconds}s ($seeds seeds${FUZZ_SEED:+, random seed $FUZZ_SEED})"
  rc=0
  ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1 \
    "$exe" "$work" "${dict[@]}" "${seed_arg[@]}" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 \
      -print_final_stats=1 -artifact_prefix="$artifacts/$name-" >"$log" 2>&1 || rc=$?
  execs=$(awk '/stat::number_of_executed_units/ {print $2}' "$log" | tail -n1)
  cov0=$( (grep -E '#[0-9]+[[:space:]]+INITED' "$log" || true) | (grep -oE 'cov: [0-9]+' || true) | tail -n1 | awk '{print $2}')
  cov1=$( (grep -oE 'cov: [0-9]+' "$log" || true) | tail -n1 | awk '{print $2}')
  corpus=$(find "$work" -type f | wc -l)
  new="?"
  [ -n "$cov0" ] && [ -n "$cov1" ] && new=$((cov1 - cov0))
  input=$( (grep -oE 'Test unit written to [^ ]+' "$log" || true) | tail -n1 | sed 's/Test unit written to //')
  if [ "$rc" -eq 0 ]; then
    result=ok
    crashes=0
    echo "   ok: ${execs:-?} executions, coverage ${cov0:-?} -> ${cov1:-?}"
  else
    failed=$((failed + 1))
    crashes=1
    what=$( (grep -oE 'ERROR: (libFuzzer|AddressSanitizer|LeakSanitizer|UndefinedBehaviorSanitizer)[^(]*' "$log" || true) | head -n1)
    [ -n "$what" ] || what=$(grep -m1 -oE 'runtime error: .{0,80}' "$log" || true)
    [ -n "$what" ] || what="exit $rc"
    result="FAILED"
    echo "   FAILED ($what): log $log" >&2
    tail -n 40 "$log" >&2
    if [ -n "$input" ]; then
      failures+=("fuzz_$name: $what; input $input; reproduce: $exe $input")
    else
      failures+=("fuzz_$name: $what; no input saved (exit $rc); log $log")
    fi
  fi
  rows+=("$(printf '%-22s %12s %8s %8s %6s %7s %7s  %s' "$name" "${execs:-?}" "${cov0:-?}" "${cov1:-?}" "$new" \
    "$seeds->$corpus" "$crashes" "$result")")
  ran=$((ran + 1))
  rm -rf "$work"
  work=""
done
[ "$ran" -gt 0 ] || { echo "run_fuzzers: no target matched FUZZ_TARGETS='${FUZZ_TARGETS:-}'" >&2; exit 1; }
echo
echo "fuzz summary (${seconds}s per target)"
printf '%-22s %12s %8s %8s %6s %7s %7s  %s\n' target runs cov0 cov1 new corpus crashes result
for line in "${rows[@]}"; do echo "$line"; done
echo "fuzz: $((ran - failed)) passed, $failed failed"
if [ "$failed" -gt 0 ]; then
  for f in "${failures[@]}"; do echo "FUZZ FAILURE: $f" >&2; done
  exit 1
fi
