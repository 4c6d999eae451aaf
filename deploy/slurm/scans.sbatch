#!/usr/bin/env bash
# Many scans, one Slurm array task each: `laserprof-pipe process --scan-list LIST --index auto`.
#
#   n=$(grep -cv '^\s*\(#\|$\)' scans.csv); n=$((n - 1))          # scans in the list (header off)
#   array=$(sbatch --parsable --array=0-$((n - 1))%32 deploy/slurm/scans.sbatch scans.csv results/ \
#       --raw '{scan}/scan_raw.csv' --images '{scan}/images' --front front.json --rear rear.json \
#       --pq 32.358in)
#   sbatch --dependency=afterany:$array deploy/slurm/summary.sbatch scans.csv results/ results/scans_summary.csv
#
# Task K processes row K of the list into results/<its out folder>/ and leaves status.json there
# (ok, partial or failed, and why). An array with fewer tasks than scans gives each task a
# contiguous run of rows. LASERPROF_BIN names the folder of the laserprof binaries (default: PATH).
#SBATCH --job-name=laserprof-scans
#SBATCH --cpus-per-task=1
#SBATCH --output=laserprof-scans-%A_%a.log
set -euo pipefail
if [ $# -lt 2 ]; then
  echo "usage: sbatch --array=0-(N-1) $0 LIST OUT_ROOT --raw '{scan}/...' [process flags...]" >&2
  exit 2
fi
list=$1
root=$2
shift 2
pipe=${LASERPROF_BIN:+$LASERPROF_BIN/}laserprof-pipe
TIMEFORMAT="laserprof-pipe process: %R s wall, %U s user, %S s system"
time "$pipe" process --scan-list "$list" --index auto --out "$root" \
  --jobs "${SLURM_CPUS_PER_TASK:-1}" --quiet "$@"
