#!/usr/bin/env bash
# Runs every test of the project: native unit and integration tests, the wasm bindings under
# node, and the browser end-to-end tests. Sets up what it needs first (idempotent).
set -euo pipefail
cd "$(dirname "$0")/.."

bash scripts/setup.sh

echo "== native tests (cargo test)"
cargo test --workspace --release

echo "== wasm bindings (wasm-pack test --node)"
(cd crate && wasm-pack test --node --release -- --test wasm)

echo "== browser end-to-end tests"
bash scripts/build-web.sh
node tests/e2e/run.mjs
