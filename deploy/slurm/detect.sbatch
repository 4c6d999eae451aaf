#!/usr/bin/env bash
# One shard of a peak-detection run over a folder of images: a Slurm array task.
#
#   sbatch --array=0-15 deploy/slurm/detect.sbatch IMAGES SHARDS [laserprof-peak detect flags...]
#
# Task K of N analyses the K-th contiguous block of the folder's sorted images (laserprof-peak
# detect --shard auto) and writes SHARDS/shard-KKKKK.csv; merge.sbatch puts the shards back
# together, byte-identical to one run over the whole folder. LASERPROF_BIN names the folder of
# the laserprof binaries (default: found on PATH).
#SBATCH --job-name=laserprof-detect
#SBATCH --cpus-per-task=1
#SBATCH --output=laserprof-detect-%A_%a.log
set -euo pipefail
if [ $# -lt 2 ]; then
  echo "usage: sbatch --array=0-(N-1) $0 IMAGES SHARDS [detect flags...]" >&2
  exit 2
fi
images=$1
shards=$2
shift 2
peak=${LASERPROF_BIN:+$LASERPROF_BIN/}laserprof-peak
mkdir -p "$shards"
# The task id, not the shard index, names the file: an array starting at 1 still sorts right.
out=$(printf '%s/shard-%05d.csv' "$shards" "${SLURM_ARRAY_TASK_ID:?not a Slurm array task}")
# CPU time on stderr (the job log): what a run costs, for sizing the next one.
TIMEFORMAT="laserprof-peak detect: %R s wall, %U s user, %S s system"
time "$peak" detect --shard auto --jobs "${SLURM_CPUS_PER_TASK:-1}" --quiet "$@" -o "$out" "$images"
