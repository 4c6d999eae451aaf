#!/usr/bin/env bash
# Throughput and memory of `laserprof-peak detect` against the OpenCV-Python baseline, on the
# same files in the same run (BENCHMARKS.md, "## laserprof-peak").
#
#   bash tools/laserprof-peak/bench/compare.sh [COUNT] [WORKDIR]
#
# Needs python3 with opencv-python-headless and numpy (pip install), and /usr/bin/time.
# Images go to WORKDIR (default: a new folder from mktemp -d), never into the repository.
set -euo pipefail
cd "$(dirname "$0")/../../.."
COUNT=${1:-2000}
WORK=${2:-$(mktemp -d)}
SMALL=200

cargo build --release -p laserprof-peak-tool -p laserprof-sim-tool
PEAK=target/release/laserprof-peak
SIM=target/release/laserprof-sim

mkdir -p "$WORK"
gen() { # gen N DIR
  if [ ! -f "$2/truth.csv" ] || [ "$(ls "$2" | grep -c '\.png$')" != "$1" ]; then
    rm -rf "$2"
    "$SIM" stripes --count "$1" --out "$2" --seed 1 --noise 2 --format png >/dev/null
  fi
}
gen "$COUNT" "$WORK/big"
gen "$SMALL" "$WORK/small"
# Warm the page cache so that every contender reads from memory.
cat "$WORK"/big/*.png >/dev/null

timed() { # timed LABEL COMMAND... -> "LABEL wall_s max_rss_kb"
  local label=$1; shift
  /usr/bin/time -v "$@" 2>"$WORK/time.txt" >/dev/null || true
  local wall rss
  wall=$(awk -F': ' '/Elapsed \(wall clock\)/ {print $2}' "$WORK/time.txt" | awk -F: '{ if (NF==3) print $1*3600+$2*60+$3; else print $1*60+$2 }')
  rss=$(awk -F': ' '/Maximum resident set size/ {print $2}' "$WORK/time.txt")
  echo "$label $wall $rss"
}

echo "machine: $(nproc) cores, $(uname -m), $(python3 -c 'import cv2; print("opencv", cv2.__version__)')"
echo "label wall_s max_rss_kb images images_per_s"
report() { # report COUNT LABEL wall rss
  awk -v n="$1" -v l="$2" -v w="$3" -v r="$4" 'BEGIN { printf "%s %.3f %d %d %.1f\n", l, w, r, n, n / w }'
}
for round in 1 2; do
  read -r l w r < <(timed "opencv_2_workers" python3 tools/laserprof-peak/bench/opencv_baseline.py --workers 2 --out "$WORK/baseline.csv" "$WORK/big")
  report "$COUNT" "$l" "$w" "$r"
  read -r l w r < <(timed "laserprof_jobs_2" "$PEAK" detect --jobs 2 -q -o "$WORK/peak2.csv" "$WORK/big")
  report "$COUNT" "$l" "$w" "$r"
  read -r l w r < <(timed "laserprof_jobs_1" "$PEAK" detect --jobs 1 -q -o "$WORK/peak1.csv" "$WORK/big")
  report "$COUNT" "$l" "$w" "$r"
done
read -r l w r < <(timed "laserprof_all_rows_jobs_2" "$PEAK" detect --all-rows --jobs 2 -q -o "$WORK/all2.csv" "$WORK/big")
report "$COUNT" "$l" "$w" "$r"
read -r l w r < <(timed "laserprof_all_rows_jobs_1" "$PEAK" detect --all-rows --jobs 1 -q -o "$WORK/all1.csv" "$WORK/big")
report "$COUNT" "$l" "$w" "$r"
read -r l w r < <(timed "laserprof_jobs_2_${SMALL}_images" "$PEAK" detect --jobs 2 -q -o "$WORK/small.csv" "$WORK/small")
report "$SMALL" "$l" "$w" "$r"
read -r l w r < <(timed "laserprof_all_rows_jobs_2_${SMALL}_images" "$PEAK" detect --all-rows --jobs 2 -q -o "$WORK/small_all.csv" "$WORK/small")
report "$SMALL" "$l" "$w" "$r"
cmp "$WORK/peak1.csv" "$WORK/peak2.csv" && echo "jobs 1 and jobs 2 outputs are identical"
cmp "$WORK/all1.csv" "$WORK/all2.csv" && echo "all-rows jobs 1 and jobs 2 outputs are identical"
# Accuracy of both on the same files against truth.csv (centre row), as a sanity check.
python3 - "$WORK" <<'PY'
import csv, os, sys
work = sys.argv[1]
truth = {}
for r in csv.DictReader(open(os.path.join(work, "big", "truth.csv"))):
    truth[(r["file"], int(r["row"]))] = float(r["centre"])
def rms(rows):
    errs = [(loc - truth[(os.path.basename(p), 384)]) ** 2 for p, loc in rows]
    return (sum(errs) / len(errs)) ** 0.5
base = [(r["path"], float(r["location"])) for r in csv.DictReader(open(os.path.join(work, "baseline.csv")))]
ours = [(r["path"], float(r["location"])) for r in csv.DictReader(open(os.path.join(work, "peak2.csv"))) if r["status"] == "ok"]
print(f"RMS error vs truth, centre row: opencv parabola {rms(base):.4f} px, laserprof-peak ni width 5 {rms(ours):.4f} px ({len(ours)} ok)")
PY
