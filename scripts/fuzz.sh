#!/usr/bin/env bash
# Coverage-guided fuzzing (cargo-fuzz, libFuzzer) of every target in fuzz/fuzz_targets/:
#
#   scripts/fuzz.sh [SECONDS_PER_TARGET] [TARGET...]      (default 60 s, every target)
#   FUZZ_RUNS=1000000 scripts/fuzz.sh 3600 ulog_read     (stop at 10^6 executions, or the time)
#   FUZZ_SANITIZER=none scripts/fuzz.sh ...               (no AddressSanitizer: 3-5 times faster)
#
# Each reader has two targets: `<reader>_read` (the reader and `inspect` alone, hundreds to
# thousands of executions per second: the one that reaches the 10^6 executions of issue 10) and
# `<reader>` (end to end with the fit, tens per second: the one that finds estimator bugs). The
# twins share their input layout, seeds and regression inputs.
#
# 1. writes the seed corpora into fuzz/corpus/<target>/ (generated fixtures, and shortened copies
#    of the real logs in ../shared/data when present; nothing of them is committed), and adds the
#    committed crash inputs of fuzz/regressions/<target>/ (for `<reader>_read`, also those of
#    fuzz/regressions/<reader>/);
# 2. replays every one of those regression inputs once: each is a crash that was fixed, and
#    must stay fixed (fuzz/regressions/open/ holds the reported, unfixed ones: listed, not run);
# 3. builds the targets with overflow checks and debug assertions (`-a`) and AddressSanitizer,
#    and runs each for SECONDS_PER_TARGET (or until FUZZ_RUNS executions, when set and sooner)
#    in libFuzzer's fork mode with one job (run it under `nice -n 19` on a shared machine), which goes on after a crash,
#    timeout or out-of-memory and saves each input to fuzz/artifacts/<target>/;
# 4. prints executions, seconds, executions per second, coverage (cov: edges, ft: features) and
#    findings per target, and the total time.
#
# Findings are panics (overflow included), hangs over TIMEOUT_S, and allocations over
# MALLOC_LIMIT_MB; leaks are not looked for (-detect_leaks=0: they cost a third of the speed and
# a reader that returns frees everything it allocated).
#
# Exits non-zero when a regression input fails or a run found anything. A target added to
# fuzz/fuzz_targets/ (and to fuzz/Cargo.toml) is picked up without changes here. Uses the nightly
# toolchain when installed; otherwise stable with RUSTC_BOOTSTRAP=1 and no sanitizer (panics,
# overflows, hangs and huge allocations are still found; Rust code needs the sanitizer little).
set -euo pipefail
cd "$(dirname "$0")/.."

SECONDS_PER_TARGET="${1:-60}"
shift || true
FUZZ_RUNS="${FUZZ_RUNS:-}"   # stop a target after this many executions (libFuzzer -runs)
STARTED_S=$(date +%s)
MAX_LEN=16384            # the seeds are at most 16 KiB (fuzz/seeds)
TIMEOUT_S=10             # one input running longer than this is a hang
RSS_LIMIT_MB=2048        # the resident set; a single allocation above MALLOC_LIMIT_MB is an OOM finding
MALLOC_LIMIT_MB=1024

log() { printf '[fuzz] %s\n' "$*" >&2; }

if ! command -v cargo-fuzz >/dev/null 2>&1; then
  log "cargo-fuzz is not installed: run scripts/setup.sh"
  exit 1
fi
if rustup toolchain list 2>/dev/null | grep -q '^nightly'; then
  fuzz() { cargo +nightly fuzz "$@"; }
  SANITIZER="${FUZZ_SANITIZER:-address}"
else
  log "no nightly toolchain: stable with RUSTC_BOOTSTRAP=1, without AddressSanitizer"
  fuzz() { RUSTC_BOOTSTRAP=1 cargo fuzz "$@"; }
  SANITIZER=none
fi
# Each sanitizer builds into a directory of its own, so that switching does not rebuild all.
BUILD=()
if [ "$SANITIZER" != address ]; then
  BUILD=(--target-dir "fuzz/target-$SANITIZER")
fi

if [ "$#" -gt 0 ]; then
  targets=("$@")
else
  targets=()
  for file in fuzz/fuzz_targets/*.rs; do
    targets+=("$(basename "$file" .rs)")
  done
fi

log "seed corpora"
cargo run -q --release --manifest-path fuzz/Cargo.toml -p magcomp-fuzz-seeds -- \
  "$PWD/fuzz/corpus" "$PWD/../shared/data"
# The regression inputs of a target: its own, and for a reader-only twin `<reader>_read` those of
# `<reader>` (the same input layout).
regressions() {
  local dir
  for dir in "fuzz/regressions/$1" "fuzz/regressions/${1%_read}"; do
    [ -d "$dir" ] || continue
    find "$dir" -maxdepth 1 -type f
    [ "$1" != "${1%_read}" ] || break
  done | sort
}

for target in "${targets[@]}"; do
  mkdir -p "fuzz/corpus/$target" "fuzz/artifacts/$target"
  for input in $(regressions "$target"); do
    cp -f "$input" "fuzz/corpus/$target/"
  done
done

log "building ${targets[*]} (overflow checks, debug assertions, sanitizer: $SANITIZER)"
for target in "${targets[@]}"; do
  fuzz build "${BUILD[@]}" -a -s "$SANITIZER" "$target" >/dev/null 2>fuzz/build.log || {
    cat fuzz/build.log >&2
    exit 1
  }
done

failed=0
mkdir -p fuzz/logs
for target in "${targets[@]}"; do
  for input in $(regressions "$target"); do
    if fuzz run "${BUILD[@]}" -a -s "$SANITIZER" "$target" "$input" >"fuzz/logs/$target.replay.log" 2>&1; then
      log "regression ok: $input"
    else
      log "REGRESSION FAILS: $input (fuzz/logs/$target.replay.log)"
      grep -m3 -E 'panicked|ERROR:' "fuzz/logs/$target.replay.log" >&2 || true
      failed=1
    fi
  done
done

open_findings=$(find fuzz/regressions/open -type f 2>/dev/null | sort || true)
if [ -n "$open_findings" ]; then
  log "known open findings, not replayed (fuzz/regressions/README.md):"
  printf '  %s\n' $open_findings >&2
fi

summary=()
runs=()
if [ -n "$FUZZ_RUNS" ]; then
  runs=(-runs="$FUZZ_RUNS")
fi
for target in "${targets[@]}"; do
  before=$(find "fuzz/artifacts/$target" -type f 2>/dev/null | sort || true)
  log "fuzzing $target for ${SECONDS_PER_TARGET} s${FUZZ_RUNS:+ or $FUZZ_RUNS executions}"
  fuzz run "${BUILD[@]}" -a -s "$SANITIZER" "$target" "fuzz/corpus/$target" -- \
    -max_total_time="$SECONDS_PER_TARGET" "${runs[@]}" -max_len="$MAX_LEN" -timeout="$TIMEOUT_S" \
    -rss_limit_mb="$RSS_LIMIT_MB" -malloc_limit_mb="$MALLOC_LIMIT_MB" \
    -fork=1 -ignore_crashes=1 -ignore_timeouts=1 -ignore_ooms=1 -detect_leaks=0 \
    >"fuzz/logs/$target.log" 2>&1 || true
  # Fork mode's status line: `#EXECS: cov: C ft: F corp: N exec/s: R oom/timeout/crash: O/T/C time: Ss ...`
  stats=$(grep -E '^#[0-9]+: cov:' "fuzz/logs/$target.log" | tail -1 || true)
  execs=$(sed -nE 's/^#([0-9]+):.*/\1/p' <<<"$stats")
  # The status line's exec/s is that of the last job; the run's rate is executions over time.
  elapsed=$(sed -nE 's/.* time: ([0-9]+)s.*/\1/p' <<<"$stats")
  rate=$([ -n "$execs" ] && [ "${elapsed:-0}" -gt 0 ] && echo $((execs / elapsed)) || echo "?")
  cov=$(sed -nE 's/.* cov: ([0-9]+).*/\1/p' <<<"$stats")
  ft=$(sed -nE 's/.* ft: ([0-9]+).*/\1/p' <<<"$stats")
  counts=$(sed -nE 's/.*oom\/timeout\/crash: ([0-9]+\/[0-9]+\/[0-9]+).*/\1/p' <<<"$stats")
  after=$(find "fuzz/artifacts/$target" -type f 2>/dev/null | sort || true)
  new=$(comm -13 <(printf '%s\n' "$before") <(printf '%s\n' "$after") | sed '/^$/d')
  findings=$(printf '%s' "$new" | grep -c . || true)
  if [ -z "$stats" ]; then
    log "$target: no status line; the run did not start (fuzz/logs/$target.log):"
    tail -5 "fuzz/logs/$target.log" >&2
    failed=1
  fi
  if [ "$findings" -gt 0 ] || { [ -n "$counts" ] && [ "$counts" != "0/0/0" ]; }; then
    failed=1
    log "$target: findings (oom/timeout/crash ${counts:-?}):"
    printf '  %s\n' $new >&2
    grep -m5 -E "panicked at|ERROR: libFuzzer|out-of-memory|timeout" "fuzz/logs/$target.log" >&2 || true
  fi
  summary+=("$(printf '%-15s %6s s %10s execs %7s exec/s  cov %5s  ft %6s  oom/timeout/crash %-7s  new inputs %s' \
    "$target" "${elapsed:-?}" "${execs:-?}" "${rate:-?}" "${cov:-?}" "${ft:-?}" "${counts:-?}" "$findings")")
done

echo "== fuzzing summary (sanitizer: $SANITIZER; logs in fuzz/logs/, findings in fuzz/artifacts/)"
printf '%s\n' "${summary[@]}"
echo "== total $(( $(date +%s) - STARTED_S )) s (seed corpora, builds, replays and fuzzing)"
exit "$failed"
