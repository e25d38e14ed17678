#!/usr/bin/env bash
# Issue 13's last take-off question: does either optimiser, at the full budget (1000
# generations), find a converged take-off of 1 body length? Seeds 1-5 of the RCGA and
# of CMA-ES, the robust preset (two worlds, upright margin 0.25), one run after another
# per optimiser (the two optimisers side by side: one core each). About 75-150 minutes
# per run on this machine, 12-25 core-hours in all: it spans sessions. Each run resumes
# from its last checkpoint, so after an interruption run this again and it goes on
# where it stopped; finished runs are skipped. Then the gate of every finished run.
#
# usage: bash scripts/takeoff_study.sh [FOLDER]   (default: runs/takeoff-study)
set -euo pipefail
# shellcheck source=scripts/resumable.sh
source "$(dirname "$0")/resumable.sh"
out=${1:-runs/takeoff-study}
mkdir -p "$out"
one() {  # optimiser: its five seeds in turn
  local seed
  for seed in 1 2 3 4 5; do
    takeoff_run "$out/full-$1-takeoff-s$seed" --preset robust --set optimizer.kind="$1" --set eval.nthread=1 --seed "$seed"
  done
}
one rcga &
rcga=$!
one cmaes &
cmaes=$!
wait "$rcga" # each optimiser's own status, so that a crashed one stops the script
wait "$cmaes"
shopt -s nullglob
done_runs=("$out"/full-*-takeoff-s*/takeoff/result.json)
[ ${#done_runs[@]} -gt 0 ] && locustjump fidelity "${done_runs[@]%/takeoff/result.json}" --stage takeoff || [ $? -eq 1 ]
