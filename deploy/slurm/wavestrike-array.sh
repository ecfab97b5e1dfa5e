#!/usr/bin/env bash
# Slurm job array for a nightly wavestrike dataset.
#
#   sbatch --array=0-15 deploy/slurm/wavestrike-array.sh pipelines/wave-effect-paper.toml /shared/runs/paper-$(date +%F)
#   sbatch --dependency=afterok:<array job id> deploy/slurm/wavestrike-stats.sh /shared/runs/paper-$(date +%F)
#
# Each array task runs one shard: wavestrike reads SLURM_ARRAY_TASK_ID and SLURM_ARRAY_TASK_COUNT,
# writes only its own files (drift/shard=K-of-N/, members/..., mcap/*.shard-K-of-N.mcap,
# manifests/shard-K-of-N.json) into the shared output directory, and skips itself if its manifest
# already exists, so a requeued or retried task is idempotent.
#SBATCH --job-name=wavestrike
#SBATCH --cpus-per-task=8
#SBATCH --mem=4G
#SBATCH --time=01:00:00
#SBATCH --requeue
#SBATCH --output=wavestrike-%A_%a.log
set -euo pipefail

pipeline="${1:?usage: wavestrike-array.sh PIPELINE OUT}"
out="${2:?usage: wavestrike-array.sh PIPELINE OUT}"
bin="${WAVESTRIKE_BIN:-wavestrike}"

: "${SLURM_ARRAY_TASK_ID:?run this script with sbatch --array}"
: "${SLURM_ARRAY_TASK_COUNT:?run this script with sbatch --array}"

exec "$bin" run "$pipeline" --out "$out" --threads "${SLURM_CPUS_PER_TASK:-1}" --quiet
