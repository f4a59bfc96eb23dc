#!/usr/bin/env bash
# A study through a real single-node Slurm cluster (docs/studies.md):
#   1. the study (three small phantom seeds x candidates + evaluate, and a two-value compare
#      sweep) run locally with --jobs 2;
#   2. the same study submitted with --slurm --no-wait; one array task is cancelled while it
#      runs; --collect reports it without a result and merges the rest;
#   3. the re-run submits only that task, leaves every finished task's files untouched, and
#      results.csv then equals the local run's apart from the timing columns.
# The daemons (munged, slurmctld, slurmd) run from a temporary folder on free loopback ports
# and are stopped by their pids on every exit (trap); a cluster that an earlier, killed run
# left behind is stopped first (its folder is recorded in STATE_DIR).
#
# usage: slurm_study_test.sh COLONRAY_BINARY SOURCE_DIR STATE_DIR
set -euo pipefail
colonray="$1"
source_dir="$2"
state_dir="$3"

if [ "$(id -u)" -ne 0 ]; then
  echo "SKIP: the Slurm study test needs root (slurmd starts jobs as their user; CI runs as root)"
  exit 77
fi
# shellcheck source=../../scripts/lib/slurm-cluster.sh
source "$source_dir/scripts/lib/slurm-cluster.sh"

fail() { echo "FAIL: $*" >&2; exit 1; }
step_start=$SECONDS
step() { echo "--- $* ($((SECONDS - step_start)) s)"; }

mkdir -p "$state_dir"
slurm_cluster_reap "$state_dir/cluster-dir"
work=$(mktemp -d /tmp/colonray-study-slurm.XXXXXX)
cleanup() {
  local rc=$?
  slurm_cluster_stop "$work/cluster"
  rm -f "$state_dir/cluster-dir"
  if [ "$rc" -ne 0 ]; then
    echo "test failed (exit $rc); daemon logs:" >&2
    tail -n 15 "$work"/cluster/*.log >&2 2>/dev/null || true
  fi
  rm -rf "$work"
  exit "$rc"
}
trap cleanup EXIT
trap 'exit 130' INT TERM
echo "$work/cluster" >"$state_dir/cluster-dir"

step "starting munged, slurmctld and slurmd in $work/cluster"
slurm_cluster_start "$work/cluster"

cd "$work"
cat >small.toml <<'TOML'
[volume.phantom]
size = "small"
seed = 4

[camera]
position = [0.0, 0.0, -25.0]
look_at = [0.0, 0.0, 20.0]
width = 48
height = 32
TOML
cat >study.toml <<'TOML'
[study]
name = "slurm-test"

[[input]]
phantom = "small"
seeds = [1, 2, 3]

[[command]]
run = "candidates"

[[command]]
run = "compare"
scene = "small.toml"
sweep = ["surface.step=1,2"]

[slurm]
partition = "colonraytest"
memory = "512M"
cpus_per_task = 1
sbatch = ["--comment=colonray-study-test"]
setup = ["export COLONRAY_STUDY_TEST_SETUP=1"]
TOML
tasks=9

step "local run (--jobs 2)"
"$colonray" -q study study.toml -o local --jobs 2 || fail "the local study failed"
[ "$(tail -n +2 local/results.csv | wc -l)" -eq "$tasks" ] || fail "local/results.csv should have $tasks rows"
[ "$(tail -n +2 local/results.csv | cut -d, -f6 | sort -u)" = "ok" ] || fail "every local task should be ok: $(cat local/results.csv)"

step "Slurm run (--no-wait), cancelling one running array task"
"$colonray" -q study study.toml -o slurm --slurm --no-wait --array-throttle 2 >submit.out 2>&1 ||
  { cat submit.out; fail "submitting failed"; }
job=$(cat slurm/slurm/submit-0.job)
[ -n "$job" ] || fail "no job id in slurm/slurm/submit-0.job"
script=slurm/slurm/submit-0.sh
for line in "#SBATCH --array=0-$((tasks - 1))%2" "#SBATCH --partition=colonraytest" "#SBATCH --mem=512M" \
            "#SBATCH --cpus-per-task=1" "#SBATCH --comment=colonray-study-test" "export COLONRAY_STUDY_TEST_SETUP=1"; do
  grep -qxF -- "$line" "$script" || fail "$script lacks the line: $line"
done
# Cancel an array task while it runs and before its folder appears; should a task finish in
# the moment between the look and the cancel, try the next one.
victim=""
deadline=$((SECONDS + 240))
while [ -z "$victim" ]; do
  [ $SECONDS -lt $deadline ] || fail "no running array task could be cancelled in time"
  for element in $(squeue -h -j "$job" -t RUNNING -o '%i' 2>/dev/null); do
    index=${element##*_}
    id=$(sed -n "$((index + 1))p" slurm/slurm/submit-0.tasks)
    [ -e "slurm/tasks/$id" ] && continue
    scancel "$element"
    while squeue -h -j "$element" 2>/dev/null | grep -q .; do sleep 0.2; done
    if [ ! -e "slurm/tasks/$id" ]; then victim="$id"; break; fi
  done
  [ -n "$victim" ] || sleep 0.2
done
echo "cancelled array task $element: $victim"
step "waiting for job $job to leave the queue"
while squeue -h -j "$job" 2>/dev/null | grep -q .; do sleep 0.5; done

step "--collect merges what finished"
set +e
"$colonray" -q study --collect slurm >collect.out 2>&1
rc=$?
set -e
[ "$rc" -eq 1 ] || { cat collect.out; fail "--collect with a task missing should exit 1, got $rc"; }
grep -q "8/9 tasks finished" collect.out || { cat collect.out; fail "--collect should count 8 of 9 tasks"; }
grep -q "^$victim,.*,missing," slurm/results.csv || fail "results.csv should list $victim as missing"
grep -q "$victim" slurm/report.html || fail "report.html should name the missing task $victim"
grep -q "CANCELLED" slurm/report.html || fail "report.html should show the end of the cancelled task's Slurm output"
[ -e "slurm/tasks/$victim" ] && fail "the cancelled task has a result folder"
# What the killed task left is only its temporary (".<id stem>.partial-<pid>-<n>..."), if anything.
for left in $(ls -A slurm/tasks | grep '^\.' || true); do
  echo "left by the killed task: $left"
  case "$left" in .${victim%%.*}.partial-*) ;; *) fail "unexpected leftover slurm/tasks/$left" ;; esac
done

step "re-run: only $victim is submitted"
stat -c '%n %i %Y' slurm/tasks/*/status.json | sort >before.txt
"$colonray" -q study study.toml -o slurm --slurm --poll 0.5 >rerun.out 2>&1 || { cat rerun.out; fail "the re-run failed"; }
grep -q "8 finished already, 1 to run" rerun.out || { cat rerun.out; fail "the re-run should run 1 task"; }
[ "$(cat slurm/slurm/submit-1.tasks)" = "$victim" ] || fail "submit-1.tasks should hold only $victim: $(cat slurm/slurm/submit-1.tasks)"
stat -c '%n %i %Y' slurm/tasks/*/status.json | sort | grep -v "/$victim/" >after.txt
diff before.txt after.txt || fail "finished tasks were touched by the re-run"
[ -f "slurm/tasks/$victim/status.json" ] || fail "the re-run did not finish $victim"
[ -z "$(ls -A slurm/tasks | grep '^\.' || true)" ] || fail "the re-run left temporaries: $(ls -A slurm/tasks)"

step "results.csv of Slurm equals the local run's apart from timings"
# Drop the timing and memory columns (wall_s, cpu_s, peak_rss_mib and every *_s figure).
strip() {
  awk -F, 'NR == 1 { for (i = 1; i <= NF; ++i) keep[i] = ($i != "peak_rss_mib" && $i !~ /_s$/) }
           { out = ""; for (i = 1; i <= NF; ++i) if (keep[i]) out = out (out == "" ? "" : ",") $i; print out }' "$1"
}
strip local/results.csv >local.csv
strip slurm/results.csv >slurm.csv
diff local.csv slurm.csv || fail "results.csv differs between the local and the Slurm run"
grep -q "FROC across scans" slurm/report.html || fail "report.html has no FROC plot"
grep -q "Sweeps: error against run time" slurm/report.html || fail "report.html has no sweep section"
step "passed"
