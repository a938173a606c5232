#!/usr/bin/env bash
# Benchmarks that print numbers (never pass/fail): the fit natively and as wasm under node, the
# IGRF evaluator and the readers. Targets are in the issue notes and the README.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cargo run --release -q -p magcomp --example bench_fit
cargo run --release -q -p magcomp --example bench_igrf
cargo run --release -q -p magcomp --example bench_read
(cd crate && wasm-pack --quiet build --target web --release --no-typescript --no-pack \
  --out-dir ../target/bench-wasm --out-name magcomp)
node scripts/bench-wasm.mjs target/bench-wasm
