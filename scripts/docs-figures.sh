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
cp "$O/mu-gamma/linear.png" docs/atlas-mu-gamma-linear.png
cp "$O/cm/compare_difference.png" docs/compare-difference.png
cp "$O/dx/before-frf-0.png" docs/diagnose-before-frf.png
cp "$O/dx/after-frf-0.png" docs/diagnose-after-frf.png
cp "$O/trigger/trigger.png" docs/trigger-mu-ks.png
cp "$O/crit/criticality.png" docs/criticality-mu-gamma.png
cp "$O/tol/probability.png" docs/probability-mu-gamma.png
cp "$O/sobol/sensitivity.png" docs/sensitivity-design.png
ls -l docs/*.png
