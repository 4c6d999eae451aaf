#!/usr/bin/env bash
# Puts the shards of detect.sbatch together into one file, byte-identical to one unsharded
# `laserprof-peak detect` run; submit it to start after the whole array succeeded:
#
#   array=$(sbatch --parsable --array=0-15 deploy/slurm/detect.sbatch IMAGES SHARDS)
#   sbatch --dependency=afterok:$array --kill-on-invalid-dep=yes deploy/slurm/merge.sbatch SHARDS peaks.csv
#
# laserprof-peak merge checks every shard's header and trailer: a missing, repeated or cut-short
# shard is an error naming it, never a silently shorter file.
#SBATCH --job-name=laserprof-merge
#SBATCH --cpus-per-task=1
#SBATCH --output=laserprof-merge-%j.log
set -euo pipefail
if [ $# -ne 2 ]; then
  echo "usage: sbatch --dependency=afterok:ARRAY_JOB $0 SHARDS OUTPUT" >&2
  exit 2
fi
shards=$1
output=$2
peak=${LASERPROF_BIN:+$LASERPROF_BIN/}laserprof-peak
exec "$peak" merge "$shards"/shard-*.csv -o "$output"
