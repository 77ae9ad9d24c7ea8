#!/usr/bin/env bash
# Kill-a-rank soak of `mpirun -np 2 affordbench run` (tests/soak/README.md): runs SCENARIO once in
# one process (the reference), then starts the MPI job with --resume again and again and SIGKILLs
# one of its ranks (drawn at random, seeded) after a random delay; mpirun then stops the job.
# After every kill each rank's shard must pass SQLite's integrity check and hold no trial twice.
# A final resume to completion must give the reference's run digest and exactly its trials.
# Usage: scripts/soak_mpi.sh [KILLS [SCENARIO]]   (default 5, scenarios/scaling.yaml)
# Environment: AFFORDBENCH (binary), SOAK_SEED (default 1), SOAK_DIR (work folder), SOAK_RANKS
# (default 2), SOAK_MAX_DELAY_S (latest kill after a start, default 40).
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
KILLS=${1:-5}
SCENARIO=${2:-$ROOT/scenarios/scaling.yaml}
AB=${AFFORDBENCH:-$ROOT/build/sim/affordbench}
RANKS=${SOAK_RANKS:-2}
MAX_DELAY=${SOAK_MAX_DELAY_S:-40}
RANDOM=${SOAK_SEED:-1}
command -v mpirun >/dev/null || { echo "soak_mpi: mpirun not found (scripts/setup.sh)" >&2; exit 2; }
"$AB" --version | grep -q '(MPI)' || { echo "soak_mpi: $AB was built without MPI" >&2; exit 2; }
WORK=${SOAK_DIR:-$(mktemp -d /tmp/affordbench-soak-mpi-XXXXXX)}
mkdir -p "$WORK"
rm -rf "$WORK/whole" "$WORK/mpi"
export AFFORDBENCH_HOME=$ROOT
sq() { sqlite3 -batch -cmd '.timeout 10000' "$@"; }
trials_of() { # the deterministic values of every trial, in key order
  sq "$1" "SELECT t.object_id, t.affordance, t.pose_index, t.outcome, t.qx, t.qy, t.qz, t.qw,
    t.tx, t.ty, t.tz, t.object_translation_m, t.steps, d.output_digest FROM trials t JOIN
    trial_digests d ON d.trial_id = t.trial_id ORDER BY 1, 2, 3"
}
rank_pid() { # the pid of rank $2 among the children of mpirun $1
  local p
  for p in $(pgrep -P "$1"); do
    if tr '\0' '\n' <"/proc/$p/environ" 2>/dev/null | grep -qx "OMPI_COMM_WORLD_RANK=$2"; then
      echo "$p"
      return
    fi
  done
}

echo "soak_mpi: reference run (1 process) into $WORK/whole"
"$AB" run "$SCENARIO" --out "$WORK/whole" --threads 1 --quiet >"$WORK/whole.log" 2>&1
REF_DIGEST=$(sq "$WORK/whole/results.sqlite" 'SELECT run_digest FROM run_replay')
JOB=(mpirun --allow-run-as-root --oversubscribe -np "$RANKS" "$AB" run "$SCENARIO"
  --out "$WORK/mpi" --threads 1 --resume --quiet)
kills=0
attempt=0
while ((kills < KILLS)); do
  attempt=$((attempt + 1))
  delay=$((2 + RANDOM % (MAX_DELAY - 1)))
  victim=$((RANDOM % RANKS))
  "${JOB[@]}" >"$WORK/attempt-$attempt.log" 2>&1 &
  job=$!
  sleep "$delay"
  pid=$(rank_pid "$job" "$victim" || true)
  if [[ -z $pid ]]; then # the job had finished (or not started its ranks yet)
    wait "$job" && status=0 || status=$?
    echo "attempt $attempt: no live rank $victim after ${delay} s (job exit $status)"
    ((status == 0)) && break
    continue
  fi
  kill -KILL "$pid"
  wait "$job" && status=0 || status=$?
  kills=$((kills + 1))
  stored=0
  for shard in "$WORK"/mpi/shards/rank-*.sqlite; do
    [[ $(sq "$shard" 'PRAGMA integrity_check') == ok ]] || { echo "FAIL: $shard corrupt"; exit 1; }
    dup=$(sq "$shard" 'SELECT count(*) FROM (SELECT 1 FROM trials GROUP BY object_id,
      affordance, pose_index HAVING count(*) > 1)')
    [[ $dup == 0 ]] || { echo "FAIL: $shard holds a trial twice"; exit 1; }
    stored=$((stored + $(sq "$shard" 'SELECT count(*) FROM trials')))
  done
  echo "attempt $attempt: killed rank $victim (pid $pid) after ${delay} s; job exit $status;" \
    "$stored trials stored in the shards"
done
echo "soak_mpi: final resume to completion"
"${JOB[@]}" >"$WORK/final.log" 2>&1 || { echo "FAIL: final resume"; cat "$WORK/final.log"; exit 1; }
DIGEST=$(sq "$WORK/mpi/results.sqlite" 'SELECT run_digest FROM run_replay')
if [[ $DIGEST != "$REF_DIGEST" ]] || ! diff -q <(trials_of "$WORK/whole/results.sqlite") \
  <(trials_of "$WORK/mpi/results.sqlite") >/dev/null; then
  echo "FAIL: the resumed MPI run differs from the reference ($DIGEST vs $REF_DIGEST)"
  exit 1
fi
echo "PASS: $kills ranks killed, the resumed run equals the reference (run digest $DIGEST," \
  "$(sq "$WORK/mpi/results.sqlite" 'SELECT count(*) FROM trials') trials)"
[[ -n ${SOAK_DIR:-} ]] || rm -rf "$WORK"
