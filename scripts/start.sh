#!/usr/bin/env bash
# The main job: sets up (idempotent), builds the page and serves web/ on localhost. It prints the
# URL to open; `?demo=1` opens straight into the simulated flight. PORT=8081 picks another port.
set -euo pipefail
cd "$(dirname "$0")/.."

bash scripts/setup.sh
bash scripts/build-web.sh
echo "[start] single-file build, works double-clicked with no server: $(pwd)/web/dist/magcomp.html"
exec node scripts/serve.mjs --root web --port "${PORT:-8080}"
