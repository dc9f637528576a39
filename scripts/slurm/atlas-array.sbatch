#!/usr/bin/env bash
# One shard of a pantoscope atlas per array task; merge the shards afterwards.
#
#   sbatch --array=0-$((N-1)) --export=ALL,SPEC=presets/atlas-mu-a.toml,OUT=out/mu-a,SHARDS=$N \
#          scripts/slurm/atlas-array.sbatch
#   pantoscope merge presets/atlas-mu-a.toml out/mu-a/shard-* --out out/mu-a
#
# Environment: SPEC (sweep spec), OUT (output root), SHARDS (= array size), optional
# PANTOSCOPE (binary, default `pantoscope` on PATH) and BACKEND (auto|cpu|gpu, default auto).
#SBATCH --job-name=pantoscope-atlas
#SBATCH --ntasks=1
#SBATCH --output=pantoscope-atlas-%A_%a.log
set -euo pipefail
: "${SPEC:?set SPEC to the sweep spec}"
: "${OUT:?set OUT to the output directory}"
: "${SHARDS:?set SHARDS to the number of array tasks}"
: "${SLURM_ARRAY_TASK_ID:?submit with sbatch --array=0-(SHARDS-1)}"
BIN="${PANTOSCOPE:-pantoscope}"
exec "$BIN" atlas "$SPEC" --out "$OUT/shard-$SLURM_ARRAY_TASK_ID" \
  --shard "$SLURM_ARRAY_TASK_ID/$SHARDS" --backend "${BACKEND:-auto}" --quiet
