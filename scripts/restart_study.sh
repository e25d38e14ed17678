#!/usr/bin/env bash
# Issue 14's restart comparison: each optimiser's restarts against its plain form, at
# equal budgets (100 generations of 50; an IPOP generation of 100 counts two), seeds 1-5,
# the robust take-off in two fixed worlds (docs/results.md, "Restarts against the plain
# search"). Four arms: the RCGA's two first (plain, and re-seeding the non-elites when the
# diversity falls under 0.002), then CMA-ES's two (plain, and IPOP after 20 generations
# without a new best). Two runs side by side, one core each. Each run resumes from its
# last checkpoint, so after an interruption run this again and it goes on where it
# stopped; finished runs are skipped. Then the gate of every finished run. About 7-15
# minutes a run.
#
# usage: bash scripts/restart_study.sh [FOLDER]   (default: runs/restart-study)
set -euo pipefail
# shellcheck source=scripts/resumable.sh
source "$(dirname "$0")/resumable.sh"
out=${1:-runs/restart-study}
mkdir -p "$out"
declare -A arm=(
  [rcga-plain]="--set optimizer.kind=rcga"
  [rcga-diversity]="--set optimizer.kind=rcga --set ga.restart_diversity=0.002"
  [cmaes-plain]="--set optimizer.kind=cmaes"
  [cmaes-ipop]="--set optimizer.kind=cmaes --set optimizer.restarts=ipop --set ga.restart_stagnation=20"
)
one() {  # the arm's five seeds in turn
  local seed
  for seed in 1 2 3 4 5; do
    # shellcheck disable=SC2086  # the arm's overrides are words on purpose
    takeoff_run "$out/$1-takeoff-s$seed" --preset robust --set worlds.count=2 --set eval.nthread=1 \
      --set ga.generations=100 ${arm[$1]} --seed "$seed"
  done
}
for opt in rcga cmaes; do
  one "$opt-plain" &
  plain=$!
  one "$opt-$([ "$opt" = rcga ] && echo diversity || echo ipop)" &
  restarted=$!
  wait "$plain" # each arm's own status, so that a crashed arm stops the script
  wait "$restarted"
done
locustjump fidelity "$out"/*-takeoff-s* --stage takeoff || [ $? -eq 1 ] # 1: a run fails the gate; the table says which
