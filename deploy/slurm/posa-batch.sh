#!/usr/bin/env bash
# posa batch as a Slurm array job: task K of N runs shard K/N of the manifest.
# Usage: sbatch --array=0-3 deploy/slurm/posa-batch.sh MANIFEST.jsonl OUT_DIR
#SBATCH --job-name=posa-batch
#SBATCH --cpus-per-task=2
#SBATCH --mem=8G
#SBATCH --time=02:00:00
#SBATCH --output=posa-batch-%A_%a.log
set -euo pipefail
manifest=${1:?usage: sbatch --array=0-(N-1) posa-batch.sh MANIFEST.jsonl OUT_DIR}
out=${2:?usage: sbatch --array=0-(N-1) posa-batch.sh MANIFEST.jsonl OUT_DIR}
k=${SLURM_ARRAY_TASK_ID:?run it as an array job: sbatch --array=0-3 ...}
n=${SLURM_ARRAY_TASK_COUNT:?run it as an array job: sbatch --array=0-3 ...}
# rayon's threads follow the CPUs Slurm gave the task
export RAYON_NUM_THREADS=${SLURM_CPUS_PER_TASK:-2}
exec "${POSA:-posa}" batch "$manifest" --out "$out" --shard "$k/$n" --resume
