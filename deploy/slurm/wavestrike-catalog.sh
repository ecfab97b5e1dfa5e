#!/usr/bin/env bash
#SBATCH --job-name=wavestrike-catalog
#SBATCH --ntasks=1
#SBATCH --time=00:30:00
#SBATCH --output=wavestrike-catalog-%j.log
# The catalog of every run under ROOT (ROOT/catalog.parquet), submitted by submit.sh --catalog
# after the night's stats job has ended, however it ended.
set -euo pipefail

root="${1:?usage: wavestrike-catalog.sh ROOT}"
bin="${WAVESTRIKE_BIN:-wavestrike}"

exec "$bin" catalog "$root" --threads "${SLURM_CPUS_PER_TASK:-1}"
