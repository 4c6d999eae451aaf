#!/usr/bin/env bash
# The cluster recipes of deploy/, run for real on this machine: a one-node Slurm cluster in a
# temporary folder, the sharded peak detection (detect.sbatch array + merge.sbatch) compared
# byte for byte with one unsharded run, a small scans array (scans.sbatch + summary.sbatch)
# compared with one-machine runs of the same scans, and the GNU parallel recipe of
# deploy/parallel/README.md compared the same way.
#
#   deploy/slurm/test-local.sh [BIN_DIR]      # BIN_DIR: built binaries [default: target/debug]
#
# Needs root on Debian or Ubuntu: slurm-wlm, munge and parallel are installed with apt-get when
# missing. Exit status 0 when every comparison holds, 1 on a mismatch or a failed job, 2 on a
# usage error, 77 (skipped, with a warning) when the packages cannot be installed or the
# daemons cannot start here. It starts its own munged, slurmctld and slurmd (ports of its own,
# state in its temporary folder), stops exactly those by pid on exit, and removes only the
# temporary folder it made (kept when a check fails, for its logs).
#
# Environment: LASERPROF_SLURM_IMAGES (images, default 300), LASERPROF_SLURM_SHARDS (array
# tasks, default 4), LASERPROF_SLURM_SIZE (image size, default 320x64),
# LASERPROF_SLURM_PARTS (default "detect scans parallel": which checks to run),
# LASERPROF_SLURM_KEEP=1 (keep the temporary folder).
set -euo pipefail

repo=$(cd "$(dirname "$0")/../.." && pwd)
bin=$(cd "${1:-${LASERPROF_BIN:-$repo/target/debug}}" 2>/dev/null && pwd) || {
  echo "test-local: binary folder ${1:-${LASERPROF_BIN:-$repo/target/debug}} not found (build first: cargo build --workspace)" >&2
  exit 2
}
images_count=${LASERPROF_SLURM_IMAGES:-300}
shards=${LASERPROF_SLURM_SHARDS:-4}
size=${LASERPROF_SLURM_SIZE:-320x64}
parts=" ${LASERPROF_SLURM_PARTS:-detect scans parallel} "
SKIP=77
started=$SECONDS

for tool in laserprof-peak laserprof-sim laserprof-pipe examples/scan_images; do
  if [ ! -x "$bin/$tool" ]; then
    echo "test-local: $bin/$tool is missing (cargo build --workspace --examples)" >&2
    exit 2
  fi
done

skip() {
  echo "test-local: WARNING: SKIPPED: $*" >&2
  exit "$SKIP"
}

# --- packages -------------------------------------------------------------------------------
missing=()
command -v slurmctld >/dev/null 2>&1 && command -v slurmd >/dev/null 2>&1 \
  && command -v sbatch >/dev/null 2>&1 || missing+=(slurm-wlm)
command -v munged >/dev/null 2>&1 || missing+=(munge)
command -v parallel >/dev/null 2>&1 || missing+=(parallel)
if [ ${#missing[@]} -gt 0 ]; then
  if [ "$(id -u)" -ne 0 ] || ! command -v apt-get >/dev/null 2>&1; then
    skip "needs ${missing[*]}; installing them takes root and apt-get"
  fi
  echo "test-local: installing ${missing[*]} with apt-get"
  export DEBIAN_FRONTEND=noninteractive
  if ! { apt-get update -q >/dev/null && apt-get install -y -q --no-install-recommends "${missing[@]}" >/dev/null; }; then
    skip "apt-get could not install ${missing[*]} (no network or no such package here)"
  fi
fi
if [ "$(id -u)" -ne 0 ]; then
  skip "the one-node cluster runs its daemons as root"
fi

# --- the cluster ----------------------------------------------------------------------------
work=$(mktemp -d "${TMPDIR:-/tmp}/laserprof-slurm.XXXXXX")
daemons=()   # pids of the daemons this script started, in start order
jobs_submitted=()
ok=0
cleanup() {
  set +e
  for job in "${jobs_submitted[@]}"; do scancel "$job" 2>/dev/null; done
  for ((i = ${#daemons[@]} - 1; i >= 0; i--)); do
    kill "${daemons[i]}" 2>/dev/null
    wait "${daemons[i]}" 2>/dev/null
  done
  if [ "$ok" = 1 ] && [ "${LASERPROF_SLURM_KEEP:-0}" != 1 ]; then
    rm -rf -- "$work"
  else
    echo "test-local: logs and files kept in $work" >&2
  fi
}
trap cleanup EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

mkdir -p "$work"/{munge,state,spool,logs}
chmod 700 "$work/munge"
dd if=/dev/urandom of="$work/munge/munge.key" bs=1024 count=1 status=none
chmod 400 "$work/munge/munge.key"
munged --foreground --force --key-file="$work/munge/munge.key" \
  --socket="$work/munge/munge.socket" --pid-file="$work/munge/munged.pid" \
  --log-file="$work/logs/munged.log" --seed-file="$work/munge/munged.seed" \
  >"$work/logs/munged.out" 2>&1 &
daemons+=($!)

port_free() { ! (exec 3<>"/dev/tcp/127.0.0.1/$1") 2>/dev/null; }
port=$((20000 + ($$ % 20000) * 2))
while ! port_free "$port" || ! port_free $((port + 1)); do port=$((port + 2)); done
host=$(hostname -s)
node=laserprof-node
cpus=$(nproc)
cat >"$work/slurm.conf" <<EOF
ClusterName=laserprof-test
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$port
SlurmdPort=$((port + 1))
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$work/munge/munge.socket
CredType=cred/munge
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/logs/slurmctld.log
SlurmdLogFile=$work/logs/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
MpiDefault=none
SwitchType=switch/none
ReturnToService=2
MinJobAge=3600
SlurmdTimeout=60
NodeName=$node NodeHostname=$host NodeAddr=127.0.0.1 CPUs=$cpus State=UNKNOWN
PartitionName=test Nodes=$node Default=YES MaxTime=INFINITE State=UP
EOF
export SLURM_CONF=$work/slurm.conf
for _ in $(seq 50); do [ -S "$work/munge/munge.socket" ] && break; sleep 0.1; done
[ -S "$work/munge/munge.socket" ] || skip "munged did not start ($work/logs/munged.log)"
slurmctld -D -i -f "$SLURM_CONF" >"$work/logs/slurmctld.out" 2>&1 &
daemons+=($!)
slurmd -D -N "$node" -f "$SLURM_CONF" >"$work/logs/slurmd.out" 2>&1 &
daemons+=($!)
state=
for _ in $(seq 120); do
  state=$(sinfo -h -n "$node" -o %T 2>/dev/null || true)
  [ "$state" = idle ] && break
  sleep 0.5
done
if [ "$state" != idle ]; then
  tail -n 5 "$work"/logs/slurm*.log "$work"/logs/slurm*.out >&2 || true
  skip "the one-node cluster did not come up (node state '${state:-none}'; logs in $work/logs)"
fi
echo "test-local: one-node cluster up ($cpus CPUs, ports $port-$((port + 1))) in $((SECONDS - started)) s"

fail() {
  echo "test-local: FAILED: $*" >&2
  exit 1
}
submit() {
  local id
  id=$(sbatch --parsable "$@") || fail "sbatch $*"
  id=${id%%;*}
  jobs_submitted+=("$id")
  echo "$id"
}
# Waits until none of the jobs is pending or running (10 minutes at most).
wait_for() {
  for _ in $(seq 1200); do
    [ -z "$(squeue -h -o %i -j "$(IFS=,; echo "$*")" 2>/dev/null)" ] && return 0
    sleep 0.5
  done
  fail "jobs $* still queued after 10 minutes"
}
# The states of a job's tasks, one per line (COMPLETED, FAILED, ...).
job_states() { scontrol -o show job "$1" | grep -o 'JobState=[A-Z_]*' | cut -d= -f2; }
require_completed() {
  local bad
  bad=$(job_states "$1" | grep -vc '^COMPLETED$' || true)
  [ "$bad" -eq 0 ] || fail "$2: $bad tasks did not complete ($(job_states "$1" | sort | uniq -c | xargs)); logs in $work/logs"
}
# Sum of the user + system seconds the jobs' logs report (the sbatch scripts' `time` lines).
cpu_seconds() { cat "$@" | awk '/ s user, / { for (i = 1; i <= NF; i++) { if ($(i+1) == "s" && ($(i+2) == "user," || $(i+2) == "system")) t += $i } } END { printf "%.2f", t }'; }
export LASERPROF_BIN=$bin

# --- sharded peak detection -----------------------------------------------------------------
if [[ $parts == *" detect "* || $parts == *" parallel "* ]]; then
"$bin/laserprof-sim" stripes --count "$images_count" --size "$size" --noise 2 --seed 7 \
  --out "$work/images" --quiet
TIMEFORMAT="%U %S"
single_cpu=$( { time "$bin/laserprof-peak" detect --jobs 1 --quiet -o "$work/single.csv" "$work/images" >/dev/null 2>&1; } 2>&1 ) \
  || fail "the unsharded laserprof-peak detect run"
single_cpu=$(echo "$single_cpu" | awk '{ printf "%.2f", $1 + $2 }')
fi
if [[ $parts == *" detect "* ]]; then
detect=$(submit --array=0-$((shards - 1)) --output="$work/logs/detect-%a.log" \
  "$repo/deploy/slurm/detect.sbatch" "$work/images" "$work/shards")
merge=$(submit --dependency=afterok:"$detect" --kill-on-invalid-dep=yes \
  --output="$work/logs/merge.log" "$repo/deploy/slurm/merge.sbatch" "$work/shards" "$work/merged.csv")
wait_for "$detect" "$merge"
require_completed "$detect" "detect.sbatch array"
require_completed "$merge" "merge.sbatch"
cmp "$work/single.csv" "$work/merged.csv" || fail "the merged shards differ from the unsharded run"
sharded_cpu=$(cpu_seconds "$work"/logs/detect-*.log)
echo "test-local: slurm detect: $images_count images in $shards shards, merged file identical to the unsharded run ($(wc -l <"$work/single.csv") lines); CPU: sharded $sharded_cpu s, unsharded $single_cpu s"

fi

# --- many scans -----------------------------------------------------------------------------
if [[ $parts == *" scans "* ]]; then
mkdir -p "$work/archive"
for scan in main-st:2 elm-ave:4 oak-rd:6; do   # folder:meander in degrees
  "$bin/examples/scan_images" "$work/archive/${scan%:*}" 3 16 "${scan#*:}" 2>>"$work/logs/scan_gen.log"
done
# The fourth scan's folder was never copied: its row must come out failed, naming it.
printf 'scan,out\nmain-st,\nelm-ave,elm\noak-rd,\nlost-scan,\n' >"$work/archive/scans.csv"
flags=(--raw '{scan}/scan_raw.csv' --images '{scan}/images' --front "$work/archive/main-st/front.json"
  --rear "$work/archive/main-st/rear.json" --pq 32.358in --tactile-zero-front 5in --tactile-zero-rear 5in)
scans=$(submit --array=0-3 --output="$work/logs/scans-%a.log" \
  "$repo/deploy/slurm/scans.sbatch" "$work/archive/scans.csv" "$work/results" "${flags[@]}")
summary=$(submit --dependency=afterany:"$scans" --output="$work/logs/summary.log" \
  "$repo/deploy/slurm/summary.sbatch" "$work/archive/scans.csv" "$work/results" "$work/results/scans_summary.csv")
wait_for "$scans" "$summary"
[ "$(job_states "$scans" | grep -c '^COMPLETED$')" -eq 3 ] \
  || fail "scans.sbatch: expected 3 of 4 tasks to complete ($(job_states "$scans" | xargs))"
[ "$(job_states "$summary")" = FAILED ] || fail "summary.sbatch should exit 1 over a failed scan"
table=$work/results/scans_summary.csv
[ -f "$table" ] || fail "no table over scans"
[ "$(grep -c ',ok,' "$table")" -eq 3 ] || fail "the table over scans should have 3 ok rows: $(cat "$table")"
grep -q 'lost-scan,failed,.*lost-scan does not exist' "$table" \
  || fail "the table over scans should list lost-scan as failed, naming its folder: $(cat "$table")"
for name in main-st elm-ave; do
  out=$name; [ "$name" = elm-ave ] && out=elm
  "$bin/laserprof-pipe" process "${flags[@]//\{scan\}/$work/archive/$name}" --jobs 1 --quiet \
    --out "$work/one-machine/$name" >/dev/null 2>&1 || fail "one-machine process of $name"
  cmp "$work/one-machine/$name/rings.csv" "$work/results/$out/rings.csv" \
    || fail "$name: the array's rings.csv differs from the one-machine run"
done
echo "test-local: slurm scans: 4 tasks (3 ok, 1 missing folder reported failed), summary table checked, rings identical to one-machine runs"

fi

# --- GNU parallel ---------------------------------------------------------------------------
if [[ $parts == *" parallel "* ]]; then
parallel_dir=$work/parallel
mkdir -p "$parallel_dir"
seq -w 0 $((shards - 1)) | parallel --keep-order --jobs "$cpus" \
  "$bin/laserprof-peak" detect --shard {}/"$shards" --jobs 1 --quiet \
  -o "$parallel_dir/shard-{}.csv" "$work/images" || fail "GNU parallel detect"
"$bin/laserprof-peak" merge "$parallel_dir"/shard-*.csv -o "$parallel_dir/merged.csv" || fail "merge of the GNU parallel shards"
cmp "$work/single.csv" "$parallel_dir/merged.csv" || fail "the GNU parallel shards, merged, differ from the unsharded run"
echo "test-local: GNU parallel: $shards shards merged, identical to the unsharded run"
fi

ok=1
echo "test-local: all checks passed in $((SECONDS - started)) s"
