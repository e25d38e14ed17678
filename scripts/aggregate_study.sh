#!/usr/bin/env bash
# Issue 14's randomisation comparison: how a genome's fitness sums up its randomised
# worlds. Three arms of the randomized preset's take-off (CMA-ES with IPOP, the best
# rescored) as it was when the comparison began: 100 generations and no final choice
# (150 and takeoff.select_worlds = 24 now), seeds 1-5:
#   mean4  the preset: 4 worlds drawn afresh each generation, their mean (the take-off
#          that `locustjump study --preset randomized --set ga.generations=100 --set
#          takeoff.select_worlds=0` trains for each seed, study-r5: the same config, so
#          its take-off may stand in);
#   min4   the worst of the same 4 draws (randomize.aggregate = min);
#   draw1  one fresh draw a generation (randomize.draws = 1): a quarter of the physics,
#          the best so far scored again in each generation's world.
# Each run resumes from its last checkpoint, so after an interruption run this again and
# it goes on where it stopped; finished runs are skipped. Then, for every finished run,
# the take-off's robustness grid (locustjump robustness --stage takeoff) and the gate
# (locustjump fidelity). About 9 minutes a mean4 or min4 run and 3 a draw1 run on the
# 2 cores.
#
# usage: bash scripts/aggregate_study.sh [FOLDER]   (default: runs/aggregate-study)
set -euo pipefail
# shellcheck source=scripts/resumable.sh
source "$(dirname "$0")/resumable.sh"
out=${1:-runs/aggregate-study}
mkdir -p "$out"
declare -A arm=([mean4]="" [min4]="--set randomize.aggregate=min" [draw1]="--set randomize.draws=1")
for seed in 1 2 3 4 5; do
  for name in mean4 min4 draw1; do
    run="$out/$name-takeoff-s$seed"
    # shellcheck disable=SC2086  # the arm's overrides are words on purpose
    takeoff_run "$run" --preset randomized --set ga.generations=100 --set takeoff.select_worlds=0 ${arm[$name]} \
      --seed "$seed"
    [ -f "$run/robustness/robustness.json" ] || locustjump robustness "$run" --stage takeoff >/dev/null
  done
done
locustjump fidelity "$out"/*-takeoff-s* --stage takeoff || [ $? -eq 1 ] # 1: a run fails the gate; the table says which
