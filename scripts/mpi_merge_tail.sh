#!/usr/bin/env bash
# The merge's tail in `mpirun -np 2 affordbench run` (README "Running on a cluster"): the
# streaming merge (default) against --merge-at-end (the merge after the run, as before streaming),
# alternating REPEATS times so that both see the same machine load. Prints per run the tail (from
# the last rank's end to results.sqlite in place), the objects merged while the run went, rank 0's
# merge CPU per streamed trial, the load average and the run digest, which must be one for all.
# Usage: scripts/mpi_merge_tail.sh [SCENARIO [REPEATS]]   (default scenarios/scaling.yaml, 3)
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
SCENARIO=${1:-$ROOT/scenarios/scaling.yaml}
REPEATS=${2:-3}
AB=${AFFORDBENCH:-$ROOT/build/sim/affordbench}
WORK=$(mktemp -d /tmp/affordbench-merge-tail-XXXXXX)
command -v mpirun >/dev/null || { echo "mpi_merge_tail: mpirun not found (scripts/setup.sh)" >&2; exit 2; }
"$AB" --version | grep -q '(MPI)' || { echo "mpi_merge_tail: $AB was built without MPI" >&2; exit 2; }
export AFFORDBENCH_HOME=$ROOT
load() { cut -d' ' -f1 /proc/loadavg; }
declare -A digests
printf '%-7s %-3s %8s %8s %10s %13s %5s %s\n' mode rep wall_s tail_s streamed cpu_us/trial load digest
for rep in $(seq 1 "$REPEATS"); do
  for mode in stream at-end; do
    out=$WORK/$mode-$rep
    flag=""
    [[ $mode == at-end ]] && flag="--merge-at-end"
    before=$(load)
    start=$EPOCHREALTIME
    mpirun --allow-run-as-root --oversubscribe -np 2 "$AB" run "$SCENARIO" --out "$out" \
      --threads 1 --quiet $flag >"$out.log" 2>&1
    wall=$(awk "BEGIN { printf \"%.1f\", $EPOCHREALTIME - $start }")
    digest=$(sqlite3 "$out/results.sqlite" 'SELECT run_digest FROM run_replay')
    tail_s=$(grep -o 'merge tail: [0-9.]* s' "$out.log" | awk '{print $3}')
    streamed=$(grep -o 'streaming merge: [0-9]* objects' "$out.log" | awk '{print $3}' || true)
    cpu=$(grep -o 'merge CPU [0-9.]* us' "$out.log" | awk '{print $3}' || true)
    digests[$digest]=1
    printf '%-7s %-3s %8s %8s %10s %13s %5s %s\n' "$mode" "$rep" "$wall" "$tail_s" \
      "${streamed:--}" "${cpu:--}" "$before" "$digest"
  done
done
echo "distinct run digests: ${#digests[@]} (must be 1); load now $(load); work: $WORK"
