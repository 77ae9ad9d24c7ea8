#!/usr/bin/env bash
# How stable are bench's speed ratios on this machine? Runs SCENARIO (default: ci-smoke) N times
# (default 5) and prints, per run, the raw speed and the calibrated cost ratios that `affordbench
# bench` compares, then each figure's max/min over the runs: the spread a --tolerance must cover.
#   scripts/bench_stability.sh [N [SCENARIO]]
set -euo pipefail
cd "$(dirname "$0")/.."
runs="${1:-5}"
scenario="${2:-scenarios/ci-smoke.yaml}"
exe="${AFFORDBENCH_BUILD_DIR:-build}/sim/affordbench"
export AFFORDBENCH_HOME="${AFFORDBENCH_HOME:-$PWD}"
scratch="$(mktemp -d)"
trap 'rm -rf "$scratch"' EXIT
fields="trials_per_s detect_ms trial_cost_ratio trial_cpu_cost_ratio detect_cost_ratio detect_cpu_cost_ratio"
echo "run $fields" | tr ' ' '\t'
for i in $(seq 1 "$runs"); do
  "$exe" run "$scenario" --out "$scratch/$i" --quiet --no-report > /dev/null
  row="$i"
  for f in $fields; do
    row+=$'\t'$(sqlite3 "$scratch/$i/results.sqlite" \
      "SELECT printf('%.3f', json_extract(performance_json, '\$.$f')) FROM run_replay")
  done
  echo "$row"
  rm -f "$scratch/$i/results.sqlite-wal" "$scratch/$i/results.sqlite-shm"
done | tee "$scratch/table"
awk -F'\t' 'NR > 0 { for (c = 2; c <= NF; ++c) { if (!(c in lo) || $c < lo[c]) lo[c] = $c;
                                              if (!(c in hi) || $c > hi[c]) hi[c] = $c } }
            END { printf "max/min"; for (c = 2; c <= 7; ++c) printf "\t%.2f", hi[c] / lo[c];
                  printf "\n" }' "$scratch/table"
echo "load average: $(cut -d' ' -f1-3 /proc/loadavg)"
