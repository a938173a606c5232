#!/usr/bin/env bash
# Builds the web page: the crate as wasm (wasm-pack, --target web) into web/pkg/, then the
# vendored uPlot, the service worker's file list and the single-file build web/dist/magcomp.html
# (scripts/build-web.mjs). Run scripts/setup.sh first on a fresh machine; scripts/start.sh and
# scripts/test.sh do.
set -euo pipefail
cd "$(dirname "$0")/.."

echo "[build-web] wasm-pack build (release)"
# wasm-opt is disabled in crate/Cargo.toml: Debian's binaryen is too old for this output.
(cd crate && wasm-pack --quiet build --target web --release --no-typescript --no-pack \
  --out-dir ../web/pkg --out-name magcomp -- --no-default-features)
node scripts/build-web.mjs
