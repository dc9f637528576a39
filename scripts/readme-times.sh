#!/usr/bin/env bash
# Time every command of README.md's tours on this machine, with the progress each prints on
# stderr (stage lines: stderr is not a terminal here). Usage: scripts/readme-times.sh [LOG]
# (after cargo build --release). Left out: diagnose-bench (hours; its own README line says so),
# the Slurm sbatch line (tests/slurm.rs runs it), gpu-check.sh and held-out.sh (scripts of their
# own), `serve` (runs until Ctrl-C; tests/viewer.rs drives it), and the `my-campaign.csv`
# placeholder (the bundled measured-example line runs instead).
set -uo pipefail
cd "$(dirname "$0")/.."
B=$(pwd)/${PANTOSCOPE:-target/release/pantoscope}
LOG=${1:-out/readme-times.log}
W=$(mktemp -d)
trap 'rm -rf "$W"' EXIT
mkdir -p "$(dirname "$LOG")" "$W/presets"
cp presets/* "$W/presets/"
cd "$W"
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-$W}"
: > "$LOG.tmp"
printf '| command | wall [s] | exit | stderr lines |\n|---|---|---|---|\n' > "$LOG.table"
t() {
  local t0 t1 rc
  t0=$(date +%s.%N)
  "$B" "$@" > "$W/stdout" 2> "$W/stderr"
  rc=$?
  t1=$(date +%s.%N)
  local s
  s=$(awk "BEGIN { print $t1 - $t0 }")
  printf '| `pantoscope %s` | %.1f | %d | %d |\n' "$*" "$s" "$rc" "$(wc -l < "$W/stderr")" >> "$LOG.table"
  { echo "### pantoscope $*  ($(printf '%.1f' "$s") s, exit $rc)"; sed 's/^/    /' "$W/stderr"; } >> "$LOG.tmp"
}
t modes --preset frame-flutter --set mu=-0.9
t boundary --preset frame-flutter --set gamma=0.5
t boundary --preset frame-flutter --set ks=1e7
t boundary --preset frame-flutter --set frame_elastic=false
t frf --preset double-mass --out out/dm
t track --preset frame-flutter --set mu=-0.9 --param ks --from 2e5 --to 1e7 --out out/ks
t simulate --preset frame-flutter --set mu=-0.9 --t 6 --out out/kb
t scan --preset frame-flutter --from -1.2 --to 1.2 --count 49 --out out/scan
t bench
t atlas presets/atlas-mu-a.toml --out out/mu-a
t atlas presets/atlas-mu-ks.toml --out out/mu-ks
t atlas presets/atlas-mu-gamma.toml --out out/mu-gamma-ex --measured presets/measured-example.csv
t compare frame-flutter frame-flutter:ks=1e7 frame-flutter:gamma=0.5 --sweep presets/atlas-mu-a.toml --out out/cm
for i in 0 1 2 3; do t atlas presets/atlas-mu-a.toml --shard $i/4 --out out/mu-a/shard-$i; done
t merge presets/atlas-mu-a.toml out/mu-a/shard-0 out/mu-a/shard-1 out/mu-a/shard-2 out/mu-a/shard-3 --out out/mu-a-merged
t atlas presets/atlas-mu-a.toml --refine 4 --out out/mu-a-r
t bench --atlas --size 256 --refine 4
t trigger presets/atlas-trigger-mu-ks.toml --out out/trigger
t criticality --design frame-flutter --out out/crit
t criticality --sweep presets/atlas-mu-gamma.toml --points 8 --out out/crit-gamma
t tolerance presets/tolerance-mu-gamma.toml --out out/p-mu-gamma
t tolerance presets/tolerance-design.toml --out out/p-design
t sensitivity presets/tolerance-design.toml --out out/sobol
t compare frame-flutter frame-flutter:ks=1e7 frame-flutter:gamma=0.5 --sweep presets/atlas-mu-a.toml --linear-only --tolerance presets/tolerance-design.toml --out out/cm-p
t synth --preset frame-flutter --effect plate_stiffness=0.5 --noise 1 --seed 7 --out out/synth
t mu-estimate --data out/synth
t replay --data out/synth --preset double-mass --out out/rp
t diagnose --data out/synth --preset frame-flutter --out out/dx
t synth --preset frame-flutter --layout rig --installed ks_n_per_m=0.8 --seed 5 --out out/rig
t diagnose --data out/rig --out out/rx
t synth --preset frame-flutter --layout rig --accelerometer head-cg --seed 5 --out out/rig-cg
t atlas out/dx/atlas-extended.toml --out out/dx-atlas
t rail --preset rail-thesis-1dof --speed 50 --out out/rail50
t atlas presets/atlas-rail-speed-span.toml --out out/rail
t rail-bench
cat "$LOG.table" "$LOG.tmp" > "$LOG"
rm -f "$LOG.table" "$LOG.tmp"
echo "wrote $LOG"
