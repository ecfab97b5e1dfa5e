#!/usr/bin/env bash
# Final step after all array tasks: statistics, summary.json, report and figures from the drift
# samples of every shard (no physics is rerun). deploy/slurm/submit.sh submits it after the array
# with --dependency=afterok:<array job> --kill-on-invalid-dep=yes; by hand:
#
#   sbatch --dependency=afterok:<array job id> --kill-on-invalid-dep=yes deploy/slurm/wavestrike-stats.sh OUT
#
# The binary is WAVESTRIKE_BIN if set, else `wavestrike` on PATH.
#SBATCH --job-name=wavestrike-stats
#SBATCH --time=00:15:00
#SBATCH --output=wavestrike-stats-%j.log
set -euo pipefail

out="${1:?usage: wavestrike-stats.sh OUT}"
bin="${WAVESTRIKE_BIN:-wavestrike}"

exec "$bin" stats "$out" --threads "${SLURM_CPUS_PER_TASK:-1}"
