#!/usr/bin/env bash
# The prepared device check (one run on a GPU machine, under 10 minutes on one GPU):
#   1. builds the release binary and the tests;
#   2. says up front which adapter it found, and stops (exit 3) if there is no hardware one;
#   3. runs the GPU tests (WGSL against the CPU kernel, rail shader, pipelined atlases);
#   4. `pantoscope bench` at 2^16, 2^18 and 2^20 variants: variant-steps/s, GFLOP/s, device
#      time share (timestamp queries) and the ratio to the CPU backend, measured in one run;
#   5. a 1024 x 1024 mu x a atlas, refined (6 levels), on the GPU and on the CPU: wall time,
#      cells integrated, device time, and whether the two agree cell for cell.
# Everything it prints is also kept in OUT (default out/gpu-check): bench-*.json, the atlases'
# atlas.json, summary.txt.
#
# Usage: scripts/gpu-check.sh [--allow-software-gpu] [--out DIR]
#   --allow-software-gpu  run on Mesa's lavapipe where there is no hardware adapter (for trying
#                         the script on a machine without a GPU; the figures are then lavapipe's)
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
OUT=$ROOT/out/gpu-check
SW=""
while [ $# -gt 0 ]; do
  case "$1" in
    --allow-software-gpu) SW="--allow-software-gpu" ;;
    --out) OUT=$2; shift ;;
    -h|--help) sed -n '2,16p' "$0"; exit 0 ;;
    *) echo "gpu-check: unknown argument '$1' (expected --allow-software-gpu or --out DIR)" >&2; exit 2 ;;
  esac
  shift
done
export XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-$(mktemp -d)}
START=$(date +%s)
elapsed() { echo "$(( $(date +%s) - START )) s"; }
rm -rf "$OUT"; mkdir -p "$OUT"
SUMMARY=$OUT/summary.txt
say() { echo "$*" | tee -a "$SUMMARY"; }

cd "$ROOT"
say "== gpu-check $(date -u +%FT%TZ), pantoscope $(git describe --always --dirty 2>/dev/null || echo unknown)"
cargo build --release --quiet
cargo test --release --no-run --quiet --test gpu_cpu --test rail_gpu --test pipeline 2>/dev/null
BIN=$ROOT/target/release/pantoscope
say "built ($(elapsed))"

# 2. The adapter, before anything long runs.
if ! "$BIN" scan --preset frame-flutter --from -0.9 --to -0.8 --count 2 --t 0.5 --backend gpu $SW \
    --out "$OUT/probe" --json > "$OUT/probe.json" 2> "$OUT/probe.err"; then
  msg=$(tail -n 1 "$OUT/probe.err")
  case "$msg" in
    *adapter*) say "NO HARDWARE GPU ADAPTER: $msg"
               say "(on a machine without one, --allow-software-gpu runs this check on lavapipe)"
               exit 3 ;;
    *) say "the GPU probe failed: $msg"; exit 1 ;;
  esac
fi
ADAPTER=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["backend"])' "$OUT/probe.json")
say "adapter: $ADAPTER"
command -v nvidia-smi > /dev/null && nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader \
  | sed 's/^/nvidia-smi: /' | tee -a "$SUMMARY"
case "$ADAPTER" in *llvmpipe*|*lavapipe*|*Cpu*) say "NOTE: a software adapter: these are lavapipe's figures, not a GPU's" ;; esac

# 3. GPU tests (the backend picks the hardware adapter over lavapipe where both exist).
say "-- GPU tests"
cargo test --release --quiet --test gpu_cpu --test rail_gpu --test pipeline 2>&1 | grep -E "^test result|FAILED|panicked" \
  | tee -a "$SUMMARY"
say "GPU tests done ($(elapsed))"

# 4. Throughput at three batch sizes; each bench run also measures the CPU backend (f32, f64)
# and the FMA peak, so every ratio comes from one run.
for spec in 65536:2000 262144:2000 1048576:1000; do
  n=${spec%%:*}; steps=${spec##*:}
  say "-- bench: $n variants x $steps steps"
  "$BIN" bench --variants "$n" --steps "$steps" $SW --allow-large --json > "$OUT/bench-$n.json"
  python3 - "$OUT/bench-$n.json" <<'PY' | tee -a "$SUMMARY"
import json, sys
r = json.load(open(sys.argv[1]))
rows = {x["backend"]: x for x in r["rows"]}
for k, x in rows.items():
    dev = x.get("device_seconds")
    share = f"{100 * dev / x['seconds']:.0f} %" if dev else "-"
    vs = f"{x['ratio_to_cpu_f32']:.2f}x cpu f32" if x.get("ratio_to_cpu_f32") is not None else ""
    print(f"  {k:58s} {x['variant_steps_per_s']:10.3e} variant-steps/s {x['gflops']:8.1f} GFLOP/s  device {share:>5s}  {vs}")
PY
  say "  ($(elapsed))"
done

# 5. A 1024 x 1024 refined atlas on the GPU and on the CPU.
SPEC=$OUT/atlas-1024.toml
sed -e 's/^count = 97$/count = 1024/' -e 's/^count = 21$/count = 1024/' -e 's/^name = "mu-a"$/name = "mu-a-1024"/' \
  "$ROOT/presets/atlas-mu-a.toml" > "$SPEC"
grep -q "count = 1024" "$SPEC" || { say "could not derive the 1024 x 1024 spec from presets/atlas-mu-a.toml"; exit 1; }
for b in gpu cpu; do
  say "-- atlas 1024 x 1024, refine 6, --backend $b"
  t0=$(date +%s.%N)
  "$BIN" atlas "$SPEC" --refine 6 --backend "$b" $SW --allow-large --quiet --out "$OUT/atlas-$b" > "$OUT/atlas-$b.stdout"
  t1=$(date +%s.%N)
  python3 - "$OUT/atlas-$b/atlas.json" "$t0" "$t1" <<'PY' | tee -a "$SUMMARY"
import json, sys
a = json.load(open(sys.argv[1]))
t = a["timings_s"]; r = a["refinement"]
dev = t.get("device_s")
print(f"  backend {a['backend']}: {float(sys.argv[3]) - float(sys.argv[2]):.1f} s wall (process), "
      f"linear {t['linear_s']:.1f} s, integration {t['nonlinear_s']:.1f} s, stall {t.get('stall_s', 0):.1f} s, "
      f"device {'-' if dev is None else f'{dev:.1f} s'}; cells integrated {r['integrated_cells']} of {r['integrated_cells'] + r['inferred_cells']}")
PY
done
python3 - "$OUT/atlas-gpu/atlas.csv" "$OUT/atlas-cpu/atlas.csv" <<'PY' | tee -a "$SUMMARY"
import csv, sys
def classes(p):
    with open(p) as f:
        return [(r["linear_stable"], r["class"]) for r in csv.DictReader(f)]
g, c = classes(sys.argv[1]), classes(sys.argv[2])
diff = sum(1 for x, y in zip(g, c) if x != y)
print(f"  gpu vs cpu: {diff} of {len(g)} cells differ in linear sign or class (f32 on both; a differing cell sits in the undecided band)")
PY
say "== gpu-check done in $(elapsed)"
