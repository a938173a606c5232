#!/usr/bin/env bash
# Benchmarks that print numbers (never pass/fail): the fit natively and as wasm under node, the
# IGRF evaluator, the readers, and `magcomp fit` side by side with pandas + numpy. Each prints its
# targets beside its figures, with the machine's load. Targets are in the README. The benchmark
# code is built only with the crate's `bench` feature (not into the library or the page).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
echo "[bench] $(nproc) cores, load average $(cut -d' ' -f1-3 /proc/loadavg)"
cargo run --release -q -p magcomp --features bench --example bench_fit
cargo run --release -q -p magcomp --example bench_igrf
cargo run --release -q -p magcomp --features bench --example bench_read
(cd crate && wasm-pack --quiet build --target web --release --no-typescript --no-pack \
  --out-dir ../target/bench-wasm --out-name magcomp -- --no-default-features --features bench)
node scripts/bench-wasm.mjs target/bench-wasm
bash scripts/side-by-side.sh
