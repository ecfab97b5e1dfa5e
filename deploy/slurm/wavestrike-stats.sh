#!/usr/bin/env bash
# Final step after all array tasks: statistics, summary.json, report and figures from the drift
# samples of every shard (no physics is rerun).
#
#   sbatch --dependency=afterok:<array job id> deploy/slurm/wavestrike-stats.sh OUT
#SBATCH --job-name=wavestrike-stats
#SBATCH --cpus-per-task=1
#SBATCH --mem=2G
#SBATCH --time=00:15:00
#SBATCH --output=wavestrike-stats-%j.log
set -euo pipefail

out="${1:?usage: wavestrike-stats.sh OUT}"
bin="${WAVESTRIKE_BIN:-wavestrike}"

exec "$bin" stats "$out" --threads "${SLURM_CPUS_PER_TASK:-1}"
