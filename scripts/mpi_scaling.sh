#!/usr/bin/env bash
# Scaling of `affordbench run` from 1 process to `mpirun -np 2` on this machine (README "Running
# on a cluster"): runs SCENARIO REPEATS times each way, alternating (1 process on 1 thread, then
# 2 ranks on 1 thread each), so that both see the same machine load; prints each run's wall
# time, trials/s, the load average around it, the merge time, and checks that every run has the
# same run digest.
# Usage: scripts/mpi_scaling.sh [SCENARIO [REPEATS]]   (default scenarios/scaling.yaml, 2)
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
SCENARIO=${1:-$ROOT/scenarios/scaling.yaml}
REPEATS=${2:-2}
AB=${AFFORDBENCH:-$ROOT/build/sim/affordbench}
WORK=$(mktemp -d /tmp/affordbench-scaling-XXXXXX)
command -v mpirun >/dev/null || { echo "mpi_scaling: mpirun not found (scripts/setup.sh)" >&2; exit 2; }
"$AB" --version | grep -q '(MPI)' || { echo "mpi_scaling: $AB was built without MPI" >&2; exit 2; }
export AFFORDBENCH_HOME=$ROOT
load() { cut -d' ' -f1 /proc/loadavg; }
declare -A digests
printf '%-8s %-3s %8s %9s %12s %9s %s\n' mode rep wall_s trials/s load_before merge_s digest
for rep in $(seq 1 "$REPEATS"); do
  for mode in 1proc 2ranks; do
    out=$WORK/$mode-$rep
    before=$(load)
    start=$EPOCHREALTIME
    if [[ $mode == 1proc ]]; then
      "$AB" run "$SCENARIO" --out "$out" --threads 1 --quiet >"$out.log" 2>&1
    else
      mpirun --allow-run-as-root --oversubscribe -np 2 "$AB" run "$SCENARIO" --out "$out" \
        --threads 1 --quiet >"$out.log" 2>&1
    fi
    wall=$(awk "BEGIN { printf \"%.1f\", $EPOCHREALTIME - $start }")
    trials=$(sqlite3 "$out/results.sqlite" 'SELECT count(*) FROM trials')
    digest=$(sqlite3 "$out/results.sqlite" 'SELECT run_digest FROM run_replay')
    merge=$(grep -o 'merge [0-9.]* s' "$out.log" | awk '{print $2}' || true)
    digests[$digest]=1
    printf '%-8s %-3s %8s %9.1f %12s %9s %s\n' "$mode" "$rep" "$wall" \
      "$(awk "BEGIN { print $trials / $wall }")" "$before" "${merge:--}" "$digest"
  done
done
echo "trials per run: $trials; distinct run digests: ${#digests[@]} (must be 1); work: $WORK"
[[ ${#digests[@]} == 1 ]]
