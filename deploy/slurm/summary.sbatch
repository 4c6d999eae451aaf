#!/usr/bin/env bash
# The merge step of scans.sbatch: one table over the scans of the list. Submit it with
# --dependency=afterany:<array job> so that it runs, and names them, when some scans failed.
#
#   sbatch --dependency=afterany:$array deploy/slurm/summary.sbatch scans.csv results/ results/scans_summary.csv
#
# Exit status 1 when some scans are partial or failed (the table lists each with its reason), 2
# when a scan has no outputs (its task did not run or did not finish; the error names it).
#SBATCH --job-name=laserprof-summary
#SBATCH --cpus-per-task=1
#SBATCH --output=laserprof-summary-%j.log
set -euo pipefail
if [ $# -ne 3 ]; then
  echo "usage: sbatch --dependency=afterany:ARRAY_JOB $0 LIST OUT_ROOT TABLE" >&2
  exit 2
fi
pipe=${LASERPROF_BIN:+$LASERPROF_BIN/}laserprof-pipe
exec "$pipe" summary --scan-list "$1" --out "$2" -o "$3"
