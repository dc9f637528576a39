#!/usr/bin/env bash
# The frozen held-out set of the diagnosis (docs/held-out.md): seeds and scenarios that no
# threshold, plausible range or trial rule was tuned on. Runs both layouts' matrices with the
# binary built here and writes them under out/held-out/ (about 45 min on 2 cores). A change to
# a rule of the diagnosis shows this matrix before and after in its commit.
#
#   scripts/held-out.sh            # full layout, seeds 7001-7002; rig layout, seed 7001
#   BIN=/path/to/old/pantoscope scripts/held-out.sh out/held-out-before   # the same with another build
set -euo pipefail
cd "$(dirname "$0")/.."
bin="${BIN:-target/release/pantoscope}"
out="${1:-out/held-out}"
[ -x "$bin" ] || cargo build --release
mkdir -p "$out"
"$bin" diagnose-bench --layout full --first-seed 7001 --seeds 2 | tee "$out/full.txt"
"$bin" diagnose-bench --layout rig --first-seed 7001 --seeds 1 | tee "$out/rig.txt"
grep -h "trials correct" "$out/full.txt" "$out/rig.txt"
