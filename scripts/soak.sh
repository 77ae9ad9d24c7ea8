#!/usr/bin/env bash
# Crash-and-resume soak (tests/soak/README.md): runs a scenario once uninterrupted, then starts
# `affordbench run SCENARIO --resume` again and again and SIGKILLs it at random moments (seeded),
# and finally checks that the resumed store equals the uninterrupted one: no trial lost, none
# doubled, every stored value identical except wall-clock timings, and SQLite's integrity check
# clean after every kill.
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)

usage() {
  cat <<EOF
Usage: scripts/soak.sh [KILLS] [SCENARIO]

Crash-and-resume soak of \`affordbench run\`.
  KILLS     SIGKILLs that must hit a live process (default 20)
  SCENARIO  scenario YAML (default scenarios/soak.yaml)

1. Runs SCENARIO uninterrupted on 1 thread into WORK/whole (the reference).
2. Repeatedly starts \`affordbench run SCENARIO --out WORK/killed --resume\` (--threads 1 or 2,
   drawn at random) and SIGKILLs it after a random delay: during start-up and detection, in the
   middle of the trials, or near the expected end (also hitting the summary/report phase).
   Only kills of a live process count (the wait status says SIGKILL). After every kill:
   PRAGMA integrity_check = ok, foreign_key_check empty, no duplicate trial key, the stored
   count never shrinks, and every stored trial, contact, cloud and map equals the reference's.
3. A final resume to completion, then: same runs/objects/affordance_maps/trials/contacts as
   the reference (exact values; only trials.wall_time_s, trial_id, run_id and
   runs.created_utc are ignored), same counts, no duplicates.
Prints one line per attempt and a verdict; exits 0 on PASS, 1 on any mismatch or failure.

Environment:
  AFFORDBENCH  the binary (default build/sim/affordbench)
  SOAK_SEED    seed of the kill-moment RNG (default 1)
  SOAK_DIR     work folder (default a new /tmp/affordbench-soak-XXXXXX, removed on PASS)
  SOAK_KEEP=1  keep the work folder on PASS too
EOF
}

case "${1:-}" in -h | --help)
  usage
  exit 0
  ;;
esac
KILLS=${1:-20}
SCENARIO=${2:-$ROOT/scenarios/soak.yaml}
AB=${AFFORDBENCH:-$ROOT/build/sim/affordbench}
SEED=${SOAK_SEED:-1}
if ! [[ $KILLS =~ ^[0-9]+$ ]] || ((KILLS < 1)); then
  echo "soak: KILLS must be a positive integer, got '$KILLS'" >&2
  exit 2
fi
[[ -f $SCENARIO ]] || { echo "soak: scenario '$SCENARIO' not found" >&2; exit 2; }
[[ -x $AB ]] || { echo "soak: affordbench binary '$AB' not found (set AFFORDBENCH)" >&2; exit 2; }
if ! command -v sqlite3 >/dev/null; then
  echo "soak: needs the sqlite3 CLI (apt-get install sqlite3)" >&2
  exit 2
fi
WORK=${SOAK_DIR:-$(mktemp -d /tmp/affordbench-soak-XXXXXX)}
mkdir -p "$WORK/logs"
REF=$WORK/whole/results.sqlite
STORE=$WORK/killed/results.sqlite
rm -rf "$WORK/whole" "$WORK/killed"

# ---------------------------------------------------------------------------------------------
# Helpers.
sq() { sqlite3 -batch -cmd '.timeout 10000' "$@"; }
now() { echo "$EPOCHREALTIME"; }
fcalc() { awk "BEGIN { printf \"%.3f\", $* }"; }
# Uniform draw in [0, 1) into U. Only ever called in this shell (subshells reseed $RANDOM).
RANDOM=$SEED
draw() { U=$(awk -v r=$(((RANDOM << 15) | RANDOM)) 'BEGIN { printf "%.6f", r / 1073741824 }'); }
# Rows of a table stored so far (the previous value if the store is not readable yet).
count_rows() { # $1 = store, $2 = table, $3 = previous value
  local n
  [[ -f $1 ]] || { echo "${3:-0}"; return 0; }
  n=$(sq "$1" "SELECT count(*) FROM $2" 2>/dev/null) || n=${3:-0}
  [[ $n =~ ^[0-9]+$ ]] || n=${3:-0}
  echo "$n"
}
count_trials() { count_rows "$1" trials "${2:-0}"; }
alive() { # a running (not zombie) process
  local state
  [[ -r /proc/$1/stat ]] || return 1
  read -r _ _ state _ <"/proc/$1/stat" || return 1
  [[ $state != Z ]]
}

# Exact-value projections of each table (the store's own ids and wall-clock timing left out).
TRIALS="object_id, category, affordance, kind, pose_index, qx, qy, qz, qw, tx, ty, tz, outcome,
  spawn_penetration_m, opening_after_close_m, object_translation_m, object_rotation_rad,
  sim_time_s, steps"
CONTACTS="t.object_id, t.affordance, t.pose_index, c.phase, c.seq, c.pad, c.px, c.py, c.pz,
  c.nx, c.ny, c.nz, c.impulse"
MAPS="object_id, text, kind, predicted, scores, gt_region, gt_grasp_region, gt_poses,
  predicted_poses"
OBJECTS="object_id, category, n_points, points"
RUNS="name, scenario, scenario_hash, checkpoint_hash, protocol, seed, seeds_json,
  bullet_version, binary_version, schema_version"
# Rows of table T in store A that the store B lacks (A.x EXCEPT B.x), as a count.
except_sql() { # $1 = a|b (left), $2 = b|a (right)
  local l=$1 r=$2
  cat <<EOF
SELECT 'trials', count(*) FROM (SELECT $TRIALS FROM $l.trials EXCEPT SELECT $TRIALS FROM $r.trials);
SELECT 'contacts', count(*) FROM (
  SELECT $CONTACTS FROM $l.trials t JOIN $l.contacts c USING (trial_id)
  EXCEPT SELECT $CONTACTS FROM $r.trials t JOIN $r.contacts c USING (trial_id));
SELECT 'affordance_maps', count(*) FROM (
  SELECT $MAPS FROM $l.affordance_maps EXCEPT SELECT $MAPS FROM $r.affordance_maps);
SELECT 'objects', count(*) FROM (
  SELECT $OBJECTS FROM $l.objects EXCEPT SELECT $OBJECTS FROM $r.objects);
SELECT 'runs', count(*) FROM (SELECT $RUNS FROM $l.runs EXCEPT SELECT $RUNS FROM $r.runs);
EOF
}
# Prints "table n" lines for rows of $1 that $2 does not hold; empty output = $1 is a subset.
not_in() {
  sq -separator ' ' ":memory:" "ATTACH '$1' AS a; ATTACH '$2' AS b;" "$(except_sql a b)" 2>&1 |
    awk '$2 != 0'
}
# Duplicate keys and counts of a store: "trials distinct_keys contacts distinct_contact_keys".
counts() {
  sq -separator ' ' "$1" "SELECT (SELECT count(*) FROM trials),
    (SELECT count(*) FROM (SELECT DISTINCT run_id, object_id, affordance, pose_index FROM trials)),
    (SELECT count(*) FROM contacts),
    (SELECT count(*) FROM (SELECT DISTINCT trial_id, phase, seq FROM contacts)),
    (SELECT count(*) FROM runs), (SELECT count(*) FROM affordance_maps),
    (SELECT count(*) FROM objects)"
}

FAILURES=()
fail() {
  FAILURES+=("$*")
  echo "soak: FAIL: $*"
}

# Checks after a kill: integrity, duplicates, monotone count, stored rows are reference rows.
check_store() { # $1 = label; sets STORED
  local ic fk c
  if [[ ! -f $STORE ]]; then # killed before it created the store
    ((STORED == 0)) || fail "$1: the store with $STORED trials has gone"
    return 0
  fi
  ic=$(sq "$STORE" 'PRAGMA integrity_check' 2>&1 | tr '\n' ' ')
  [[ $ic == "ok " ]] || fail "$1: integrity_check: $ic"
  fk=$(sq "$STORE" 'PRAGMA foreign_key_check' 2>&1 | head -3)
  [[ -z $fk ]] || fail "$1: foreign_key_check: $fk"
  read -r c_trials c_keys c_contacts c_ckeys _ c_maps _ <<<"$(counts "$STORE")"
  ((c_trials == c_keys)) || fail "$1: $c_trials trials but $c_keys distinct keys (doubled)"
  ((c_contacts == c_ckeys)) || fail "$1: duplicate contact rows"
  ((c_trials >= STORED)) || fail "$1: stored trials went down from $STORED to $c_trials (lost)"
  ((c_trials <= TOTAL)) || fail "$1: $c_trials trials stored, more than the $TOTAL of the run"
  c=$(not_in "$STORE" "$REF")
  [[ -z $c ]] || fail "$1: rows not in the uninterrupted run: $(echo "$c" | tr '\n' ' ')"
  STORED=$c_trials
  MAPS=$c_maps
}

# ---------------------------------------------------------------------------------------------
# 1. The uninterrupted reference run (1 thread), timing its phases by polling the store.
echo "soak: $AB"
echo "soak: scenario $SCENARIO, $KILLS kills, seed $SEED, work folder $WORK"
SOAK_START=$SECONDS
t0=$(now)
"$AB" run "$SCENARIO" --out "$WORK/whole" --threads 1 --quiet >"$WORK/logs/whole.log" 2>&1 &
pid=$!
t_first="" t_map=""
while alive $pid; do
  if [[ -z $t_map ]]; then
    (($(count_rows "$REF" affordance_maps) == 0)) || t_map=$EPOCHREALTIME
  elif [[ -z $t_first ]]; then
    (($(count_trials "$REF") == 0)) || t_first=$EPOCHREALTIME
  fi
  sleep 0.05
done
if ! wait $pid; then
  echo "soak: the uninterrupted run failed:" >&2
  tail -5 "$WORK/logs/whole.log" >&2
  exit 1
fi
t_end=$(now)
read -r TOTAL ref_keys _ _ _ REF_MAPS _ <<<"$(counts "$REF")"
if ((TOTAL != ref_keys || TOTAL == 0)); then
  echo "soak: bad reference store ($TOTAL trials, $ref_keys distinct keys)" >&2
  exit 1
fi
[[ -n $t_first ]] || t_first=$t_end
[[ -n $t_map ]] || t_map=$t_first
T_FIRST=$(fcalc "$t_first - $t0")
T_MAP=$(fcalc "$t_map - $t0")
T_WHOLE=$(fcalc "$t_end - $t0")
RATE1=$(fcalc "$TOTAL / ($t_end - $t_first + 0.5)")
echo "soak: uninterrupted: $TOTAL trials in ${T_WHOLE} s (first map stored at ${T_MAP} s, first" \
  "trial at ${T_FIRST} s, ~${RATE1} trials/s on 1 thread)"
# Trials/s per thread count, refined from each attempt's own progress.
declare -A RATE=([1]=$RATE1 [2]=$(fcalc "$RATE1 * 1.5"))

# ---------------------------------------------------------------------------------------------
# 2. Kill and resume.
STORED=0
MAPS=0
hits=0
attempt=0
max_attempts=$((4 * KILLS + 10))
declare -A PHASES=()
RESULTS=()
printf 'soak: %-7s %-4s %-7s %-8s %6s %11s  %s\n' attempt thr phase "delay/s" maps trials result
while ((hits < KILLS)); do
  attempt=$((attempt + 1))
  if ((attempt > max_attempts)); then
    fail "only $hits of $KILLS kills hit a live process in $max_attempts attempts"
    break
  fi
  draw
  threads=$(awk -v u="$U" 'BEGIN { print (u < 0.5) ? 1 : 2 }')
  remaining=$((TOTAL - STORED))
  left=$((KILLS - hits))
  draw
  # Phase: the first two kills in start-up/detection, the last two among the last trials
  # (which may also land in the summary/report phase), the others a quarter in start-up, the rest
  # mid-trials, each taking on average 1/(kills left + 1) of the remaining trials so the run
  # outlasts the kills.
  if ((hits < 2)); then
    phase=startup
  elif ((left <= 2)); then
    phase=end
  elif awk -v u="$U" 'BEGIN { exit !(u < 0.25) }'; then
    phase=startup
  else
    phase=mid
  fi
  ((remaining > 0)) || phase=startup
  draw
  case $phase in
  startup) # while maps are missing, the second kill and one in 2 later ones in detection
    if ((MAPS < REF_MAPS && hits > 0)) &&
      { ((hits == 1)) || awk -v u="$U" 'BEGIN { exit !(u < 0.5) }'; }; then
      phase=detect
    fi
    draw
    delay=$(fcalc "$U * $T_FIRST * 1.1")
    # The first kill before detection (the reference's first map), so the second finds maps
    # missing and lands in detection.
    ((hits > 0)) || delay=$(fcalc "$U * $T_MAP")
    [[ $phase == startup ]] || delay=$(fcalc "$U * ($T_FIRST - $T_MAP)")
    ;;
  mid) delay=$(fcalc "2 * $U * $remaining / (${RATE[$threads]} * ($left + 1))") ;;
  end) # a random count among the last 3 % of the trials, then a random 0-0.2 s
    end_target=$(awk -v u="$U" -v t="$TOTAL" -v s="$STORED" \
      'BEGIN { n = int(t - (0.005 + 0.025 * u) * t); print (n > s) ? n : s + 1 }')
    draw
    delay=$(fcalc "0.2 * $U")
    ;;
  esac
  log=$WORK/logs/attempt-$attempt.log
  before=$STORED
  t_start=$(now)
  "$AB" run "$SCENARIO" --out "$WORK/killed" --resume --quiet --threads "$threads" >"$log" 2>&1 &
  pid=$!
  t_trials=$t_start
  if [[ $phase == startup || $phase == detect ]]; then
    # Start-up ends with the first trial this process stores: kill then at the latest, so
    # that a resume (whose start-up is shorter than the first run's) stays in its phase.
    # Detection delays count from the first map this process stores.
    if [[ $phase == detect ]]; then
      while alive $pid && (($(count_trials "$STORE" "$before") <= before)) &&
        (($(count_rows "$STORE" affordance_maps "$MAPS") <= MAPS)); do sleep 0.05; done
      t_start=$EPOCHREALTIME
    fi
    t_kill_us=$(awk -v t="$t_start" -v d="$delay" 'BEGIN { printf "%.0f", (t + d) * 1e6 }')
    while alive $pid && ((${EPOCHREALTIME/./} < t_kill_us)) &&
      (($(count_trials "$STORE" "$before") <= before)); do sleep 0.05; done
  else
    # Mid delays count from the moment this process stores its first trial, end delays from
    # the moment the store reaches end_target.
    [[ $phase == mid ]] && target=$((before + 1)) || target=$end_target
    while alive $pid && (($(count_trials "$STORE" "$before") < target)); do sleep 0.05; done
    t_trials=$(now)
    sleep "$delay"
  fi
  if alive $pid; then kill -KILL $pid 2>/dev/null || true; fi
  rc=0
  { wait $pid; } 2>/dev/null || rc=$?
  t_stop=$(now)
  if ((rc == 137)); then
    hits=$((hits + 1))
    PHASES[$phase]=$((${PHASES[$phase]:-0} + 1))
    check_store "kill $hits (attempt $attempt)"
    result="killed ($hits/$KILLS)"
    # Refine the trial rate of this thread count from what this attempt stored.
    ran=$(fcalc "$t_stop - $t_trials")
    if [[ $phase == mid ]] && awk -v r="$ran" 'BEGIN { exit !(r > 0.5) }' &&
      ((STORED - before > 20)); then
      RATE[$threads]=$(fcalc "0.5 * ${RATE[$threads]} + 0.5 * ($STORED - $before) / $ran")
    fi
  elif ((rc == 0)); then
    check_store "attempt $attempt (exited 0)"
    result="finished before the kill"
    ((STORED == TOTAL)) || fail "attempt $attempt exited 0 with $STORED/$TOTAL trials"
  else
    fail "attempt $attempt: resume exited $rc: $(tail -2 "$log" | tr '\n' ' ')"
    break
  fi
  RESULTS+=("$STORED")
  printf 'soak: %-7s %-4s %-7s %-8s %6s %11s  %s\n' "$attempt" "$threads" "$phase" "$delay" \
    "$MAPS/$REF_MAPS" "$STORED/$TOTAL" "$result"
  ((${#FAILURES[@]} == 0)) || break
done

# ---------------------------------------------------------------------------------------------
# 3. Final resume and comparison.
if ((${#FAILURES[@]} == 0)); then
  if ! "$AB" run "$SCENARIO" --out "$WORK/killed" --resume --quiet --threads 1 \
    >"$WORK/logs/final.log" 2>&1; then
    fail "final resume failed: $(tail -2 "$WORK/logs/final.log" | tr '\n' ' ')"
  else
    check_store "after the final resume"
    read -r r_counts <<<"$(counts "$REF")"
    read -r k_counts <<<"$(counts "$STORE")"
    [[ $r_counts == "$k_counts" ]] ||
      fail "counts (trials keys contacts contact-keys runs maps objects): uninterrupted" \
        "$r_counts, resumed $k_counts"
    missing=$(not_in "$REF" "$STORE")
    [[ -z $missing ]] || fail "rows of the uninterrupted run missing or different after" \
      "resume: $(echo "$missing" | tr '\n' ' ')"
    ((STORED == TOTAL)) || fail "final store holds $STORED of $TOTAL trials"
    if grep -q '^report:' "$WORK/logs/whole.log" && [[ ! -f $WORK/killed/report/report.json ]]; then
      fail "the final resume wrote no report"
    fi
  fi
fi

echo "soak: ---- summary ----"
echo "soak: kills that hit a live process: $hits/$KILLS in $attempt attempts" \
  "(start-up ${PHASES[startup]:-0}, detection ${PHASES[detect]:-0}, mid-trials" \
  "${PHASES[mid]:-0}, near the end ${PHASES[end]:-0})"
echo "soak: stored trials after each attempt: ${RESULTS[*]:-none} (of $TOTAL)"
echo "soak: $((SECONDS - SOAK_START)) s in total"
if ((${#FAILURES[@]} == 0)); then
  echo "soak: final store equals the uninterrupted run: $TOTAL trials, $(counts "$STORE" |
    awk '{ print $3 }') contacts, $(counts "$STORE" | awk '{ print $6 }') affordance maps;" \
    "integrity ok after every kill"
  if (($(counts "$STORE" | awk '{ print $3 }') == 0)); then
    echo "soak: note: no trial touched the object (no contacts), so the contacts table was" \
      "compared empty"
  fi
  echo "soak: PASS"
  [[ ${SOAK_KEEP:-0} == 1 || -n ${SOAK_DIR:-} ]] || rm -rf "$WORK"
  exit 0
fi
echo "soak: FAIL (${#FAILURES[@]} problems; logs and stores kept in $WORK):"
printf 'soak:   %s\n' "${FAILURES[@]}"
exit 1
