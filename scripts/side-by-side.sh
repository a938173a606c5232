#!/usr/bin/env bash
# `magcomp fit` against the ten-line Python pipeline a scientist writes (pandas `read_csv` plus
# numpy least squares, scripts/side_by_side.py), on the same file, on this machine, now.
#
#   scripts/side-by-side.sh [ROWS]        (default 1000000)
#
# The file: ROWS rows of time, magnetometer x/y/z (nT) and roll/pitch/yaw (degrees), 9
# significant digits, simulated by `magcomp simulate` (about 76 MB for 1e6 rows), cached in
# ${TMPDIR:-/tmp}/magcomp-side-by-side/. Both programs get the same constant reference field.
# Prints the best and median wall time of three runs of each, magcomp's stages (`--timings`), the
# peak resident memory of each against the file size, the ratio against the target
# (magcomp ≤ 1/3 of Python) and the machine's load. A second magcomp row fits what the Python
# script fits (the full form, no lag, no robust weights), for a like-for-like comparison.
# Without Python and pandas it says so and times magcomp alone. Numbers, never pass/fail.
set -euo pipefail
cd "$(dirname "$0")/.."
ROWS="${1:-1000000}"
DIR="${TMPDIR:-/tmp}/magcomp-side-by-side"
mkdir -p "$DIR"
FILE="$DIR/sim-$ROWS.csv"

cargo build --release -q --bin magcomp
BIN="${CARGO_TARGET_DIR:-target}/release/magcomp"
if [ ! -s "$FILE" ]; then
  echo "[side-by-side] simulating $ROWS rows into $FILE" >&2
  "$BIN" simulate --samples "$ROWS" --seed 3 --convention aerospace --no-reference-columns \
    --truth "$DIR/truth-$ROWS.json" \
    | awk -F, 'NR == 1 { print; next } { printf "%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g\n", $1, $2, $3, $4, $5, $6, $7 }' \
    > "$FILE.part"
  mv "$FILE.part" "$FILE"
fi
REF="$(tr -d '\n ' < "$DIR/truth-$ROWS.json" | sed -n 's/.*"reference_ned_nt":\[\([^]]*\)\].*/\1/p')"
SIZE=$(stat -c %s "$FILE")

# Wall seconds and peak RSS (kB) of a command, via GNU time when present.
measure() {
  if [ -x /usr/bin/time ]; then
    /usr/bin/time -f '%e %M' -o "$DIR/one.txt" "$@" > /dev/null 2>> "$DIR/stderr.txt"
    cat "$DIR/one.txt"
  else
    local t0 t1
    t0=$(date +%s.%N); "$@" > /dev/null 2>> "$DIR/stderr.txt"; t1=$(date +%s.%N)
    echo "$(echo "$t1 - $t0" | bc) 0"
  fi
}
summarise() { # label, then lines "seconds kB" on stdin
  sort -n | awk -v label="$1" -v size="$SIZE" '
    { s[NR] = $1; m = ($2 > m ? $2 : m) }
    END { printf "%-28s best %6.3f s  median %6.3f s  peak memory %6.0f MB (%.2f× the file)\n",
                 label, s[1], s[int((NR + 1) / 2)], m / 1000, m * 1000 / size }'
}

: > "$DIR/stderr.txt"
for _ in 1 2 3; do measure "$BIN" fit "$FILE" --reference-ned "$REF" --timings; done > "$DIR/magcomp.txt"
grep 'timings' "$DIR/stderr.txt" | tail -1 | sed 's/^magcomp: /  magcomp stages (last run): /' >&2 || true
# The same least squares as the Python script (the full form, no lag, no robust weights), with
# the same scoring pass and report as any fit: a like-for-like row beside the target's.
for _ in 1 2 3; do
  measure "$BIN" fit "$FILE" --reference-ned "$REF" --model full --time-lag 0 --no-robust
done > "$DIR/magcomp-plain.txt"

PY=""
if command -v python3 >/dev/null 2>&1 && python3 -c 'import pandas, numpy' 2>/dev/null; then
  PY=python3
  for _ in 1 2 3; do measure python3 scripts/side_by_side.py "$FILE" "$REF"; done > "$DIR/python.txt"
fi

echo
echo "side by side on $(nproc) cores, load average $(cut -d' ' -f1-3 /proc/loadavg); $ROWS rows, $((SIZE / 1000000)) MB CSV ($FILE):"
summarise "magcomp fit (full estimator)" < "$DIR/magcomp.txt"
summarise "magcomp fit, the same lstsq" < "$DIR/magcomp-plain.txt"
if [ -n "$PY" ]; then
  summarise "pandas + numpy lstsq" < "$DIR/python.txt"
  M=$(sort -n "$DIR/magcomp.txt" | head -1 | cut -d' ' -f1)
  Q=$(sort -n "$DIR/magcomp-plain.txt" | head -1 | cut -d' ' -f1)
  P=$(sort -n "$DIR/python.txt" | head -1 | cut -d' ' -f1)
  awk -v m="$M" -v p="$P" 'BEGIN { r = m / p; printf "magcomp / python (best of 3): %.2f   (target ≤ 0.33: %s)\n", r, (r <= 1 / 3 ? "met" : "NOT met") }'
  awk -v m="$Q" -v p="$P" 'BEGIN { printf "the same lstsq (--model full --time-lag 0 --no-robust) / python: %.2f   (for comparison; the target is the full estimator'"'"'s)\n", m / p }'
  echo "python versions: $(python3 -c 'import pandas, numpy, sys; print("python", sys.version.split()[0], "pandas", pandas.__version__, "numpy", numpy.__version__)')"
else
  echo "Python with pandas and numpy is not installed here (pip install pandas numpy), so only magcomp was timed."
fi
awk -v size="$SIZE" '{ m = ($2 > m ? $2 : m) } END { r = m * 1000 / size; printf "magcomp peak memory / file size: %.2f   (target ≤ 1.5: %s)\n", r, (r <= 1.5 ? "met" : "NOT met") }' "$DIR/magcomp.txt"
