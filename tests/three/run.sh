#!/usr/bin/env bash
# The .glb in three.js in headless Chromium (opt-in; BENCHMARKS.md has the last result):
#   bash tests/three/run.sh TAKE.glb OUT_DIR [SECONDS,...]
# Needs node and npm, and Chromium (Debian: apt-get install chromium); installs three and
# puppeteer-core into tests/three/node_modules (no browser download).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
chromium="${CHROMIUM:-$(command -v chromium || command -v chromium-browser || true)}"
[ -n "$chromium" ] || { echo "tests/three: no Chromium (apt-get install chromium, or set CHROMIUM)"; exit 1; }
command -v npm >/dev/null || { echo "tests/three: no npm (apt-get install npm)"; exit 1; }
if [ ! -d "$here/node_modules/three" ] || [ ! -d "$here/node_modules/puppeteer-core" ]; then
  (cd "$here" && PUPPETEER_SKIP_DOWNLOAD=1 npm install --silent --no-audit --no-fund --no-save three@0.170.0 puppeteer-core@24)
fi
node "$here/check.mjs" "$1" "$2" "$chromium" "${3:-0,1,2,3}"
