#!/usr/bin/env bash
# Regenerate the figures README.md shows (docs/*.png) from the bundled presets, with the
# commands the README names. Usage: scripts/docs-figures.sh   (after cargo build --release)
set -euo pipefail
cd "$(dirname "$0")/.."
B=${PANTOSCOPE:-target/release/pantoscope}
O=$(mktemp -d)
trap 'rm -rf "$O"' EXIT
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-$O}"
q() { "$B" --quiet "$@" >/dev/null; }
q atlas presets/atlas-mu-gamma.toml --backend cpu --out "$O/mu-gamma"
q compare frame-flutter frame-flutter:ks=1e7 frame-flutter:gamma=0.5 --sweep presets/atlas-mu-a.toml --backend cpu --out "$O/cm"
q synth --preset frame-flutter --effect plate_stiffness=0.5 --noise 1 --seed 7 --out "$O/synth"
q diagnose --data "$O/synth" --preset frame-flutter --out "$O/dx"
q trigger presets/atlas-trigger-mu-ks.toml --backend cpu --out "$O/trigger"
q criticality --sweep presets/atlas-mu-gamma.toml --points 8 --out "$O/crit"
q tolerance presets/tolerance-mu-gamma.toml --out "$O/tol"
q sensitivity presets/tolerance-design.toml --out "$O/sobol"
q rail --preset rail-thesis-1dof --speed 50 --out "$O/rail50"
cp "$O/mu-gamma/linear.png" docs/atlas-mu-gamma-linear.png
cp "$O/cm/compare_difference.png" docs/compare-difference.png
cp "$O/dx/before-frf-0.png" docs/diagnose-before-frf.png
cp "$O/dx/after-frf-0.png" docs/diagnose-after-frf.png
cp "$O/trigger/trigger.png" docs/trigger-mu-ks.png
cp "$O/crit/criticality.png" docs/criticality-mu-gamma.png
cp "$O/tol/probability.png" docs/probability-mu-gamma.png
cp "$O/sobol/sensitivity.png" docs/sensitivity-design.png
cp "$O/rail50/rail.png" docs/rail-50.png
# The viewer of the mu x gamma atlas, served, after a click on a cell (mu -1.0, gamma 0.5):
# what `pantoscope serve out/mu-gamma` shows (needs Chromium; skipped without it).
if command -v chromium >/dev/null 2>&1; then
  "$B" --quiet serve "$O/mu-gamma" >"$O/serve.out" 2>/dev/null &
  pid=$!
  for _ in $(seq 100); do grep -q http "$O/serve.out" 2>/dev/null && break; sleep 0.1; done
  url=$(grep -o 'http://[0-9.:]*/' "$O/serve.out")
  chromium --headless --no-sandbox --disable-gpu --no-first-run --disable-background-networking \
    --disable-component-update --disable-sync --force-device-scale-factor=1 --hide-scrollbars \
    --window-size=1300,1500 --virtual-time-budget=10000 --user-data-dir="$O/profile" \
    --screenshot="$O/viewer.png" "${url}?click=0,0,200,180" 2>/dev/null
  kill -INT "$pid"; wait "$pid" || true
  cp "$O/viewer.png" docs/viewer-served.png
fi
ls -l docs/*.png
