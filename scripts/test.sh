#!/usr/bin/env bash
# Runs every test of the project: native unit and integration tests, the never-panic properties
# again with overflow checks, a short fuzzing smoke of every fuzz target, the wasm bindings under
# node, the page's modules under node, and the browser end-to-end tests. Sets up what it needs
# first (idempotent). Under CI (CI=true), a test that would skip for want of ../shared/data fails
# instead.
set -euo pipefail
cd "$(dirname "$0")/.."

bash scripts/setup.sh

echo "== the README's code map against the tracked files"
node scripts/check-code-map.mjs

echo "== native tests (cargo test, with the benchmarks' own tests: feature bench)"
cargo test --workspace --release --features magcomp/bench

echo "== never-panic properties with overflow checks and debug assertions (profile release-checked)"
checked_log=$(mktemp)
cargo test --profile release-checked -p magcomp --tests never_panic 2>&1 | tee "$checked_log"
if ! grep -qE '^test .*never_panic.* \.\.\. ok$' "$checked_log"; then
  echo "no never-panic test ran under the release-checked profile (tests must be named *never_panic*)" >&2
  exit 1
fi
rm -f "$checked_log"

echo "== fuzzing smoke (scripts/fuzz.sh, ${FUZZ_SMOKE_SECONDS:=5} s per target)"
bash scripts/fuzz.sh "$FUZZ_SMOKE_SECONDS"

echo "== wasm bindings (wasm-pack test --node)"
(cd crate && wasm-pack test --node --release -- --no-default-features --features bench --test wasm)

echo "== the page's build"
bash scripts/build-web.sh

echo "== the page's modules under node (node --test tests/node/)"
node --test tests/node/

echo "== browser end-to-end tests"
node tests/e2e/run.mjs
