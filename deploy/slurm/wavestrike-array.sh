#!/usr/bin/env bash
# Slurm job array for a nightly wavestrike dataset: one array task per shard.
#
#   deploy/slurm/submit.sh PIPELINE OUT --shards 16 --cpus 4     # this script and the stats job
#
# or by hand (the shard count is passed explicitly, so any array shape joins the same run):
#
#   WAVESTRIKE_SHARD_COUNT=16 sbatch --array=0-15 --cpus-per-task=4 deploy/slurm/wavestrike-array.sh PIPELINE OUT
#
# Each task runs shard K of N: K is SLURM_ARRAY_TASK_ID minus WAVESTRIKE_SHARD_INDEX_BASE (default
# 0; set 1 for --array=1-N), N is WAVESTRIKE_SHARD_COUNT. Without WAVESTRIKE_SHARD_COUNT wavestrike
# takes SLURM_ARRAY_TASK_COUNT, and a task of a partial array (a resubmitted --array=2) joins the
# shard count already recorded in OUT instead. A task writes only its own files
# (drift/shard=K-of-N/, members/..., mcap/*.shard-K-of-N.mcap, manifests/shard-K-of-N.json) and
# skips itself if its manifest already exists, so a requeued or resubmitted task is idempotent.
#
# The CPU request defaults to 1 (sbatch's default); ask for more with --cpus-per-task (submit.sh
# --cpus N): the worker threads follow SLURM_CPUS_PER_TASK. The binary is WAVESTRIKE_BIN if set,
# else `wavestrike` on PATH (sbatch passes the submitting shell's environment to the job).
#SBATCH --job-name=wavestrike
#SBATCH --time=01:00:00
#SBATCH --requeue
#SBATCH --output=wavestrike-%A_%a.log
set -euo pipefail

usage="usage: wavestrike-array.sh PIPELINE OUT (as an sbatch --array job)"
pipeline="${1:?$usage}"
out="${2:?$usage}"
bin="${WAVESTRIKE_BIN:-wavestrike}"

: "${SLURM_ARRAY_TASK_ID:?run this script with sbatch --array}"

shard_args=()
base="${WAVESTRIKE_SHARD_INDEX_BASE:-0}"
if [ "$base" != 0 ]; then
  case "$base" in
    '' | *[!0-9]*)
      echo "wavestrike-array.sh: WAVESTRIKE_SHARD_INDEX_BASE = '$base' is not a whole number >= 0" >&2
      exit 2
      ;;
  esac
  if [ "$SLURM_ARRAY_TASK_ID" -lt "$base" ]; then
    echo "wavestrike-array.sh: SLURM_ARRAY_TASK_ID = $SLURM_ARRAY_TASK_ID is below WAVESTRIKE_SHARD_INDEX_BASE = $base" >&2
    exit 2
  fi
  shard_args+=(--shard-index "$((SLURM_ARRAY_TASK_ID - base))")
fi
if [ -n "${WAVESTRIKE_SHARD_COUNT:-}" ]; then
  shard_args+=(--shard-count "$WAVESTRIKE_SHARD_COUNT")
fi

# The run's id (submit.sh --run-id): every task of the night carries the same one.
if [ -n "${WAVESTRIKE_RUN_ID:-}" ]; then
  shard_args+=(--run-id "$WAVESTRIKE_RUN_ID")
fi

exec "$bin" run "$pipeline" --out "$out" "${shard_args[@]}" --threads "${SLURM_CPUS_PER_TASK:-1}" --quiet
