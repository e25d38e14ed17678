#!/usr/bin/env bash
# Issue 13: what a take-off evolved on a stiff floor jumps. The contacts keep MuJoCo's
# default time constant of 0.02 s, on which a 30 g locust's feet sink millimetres
# (docs/model.md, "How deep the contacts go"); this evolves take-offs with every
# contact's time constant at TIMECONST (default 0.004 s: 0.018 mm at rest) in the
# randomized preset, CMA-ES (IPOP restarts, the preset's) and the RCGA (no restarts),
# seeds 1-3 at 100 generations (the preset's 150 cut to fit a session: state it). Two
# runs side by side, one core each, about 20 minutes a pair on this machine beside other
# jobs. Each run resumes from its last checkpoint, so after an interruption run this
# again and it goes on where it stopped; finished runs are skipped, whatever TIMECONST
# they had, so give each time constant its own FOLDER. Then the gate of every finished
# run; the script exits 0 whether the gate passes them or not (the table says), and
# nonzero if a run or the gate could not run.
#
# usage: bash scripts/stiff_floor_study.sh [FOLDER] [SEEDS] [TIMECONST]
#        (default: runs/stiff-floor-TIMECONST, seeds "1 2 3", 0.004)
set -euo pipefail
# shellcheck source=scripts/resumable.sh
source "$(dirname "$0")/resumable.sh"
timeconst=${3:-0.004}
out=${1:-runs/stiff-floor-$timeconst}
seeds=${2:-1 2 3}
mkdir -p "$out"
# one run: KIND SEED (exported for xargs, which keeps two going at a time)
stiff_run() {
  local restarts
  restarts=$([ "$1" = rcga ] && echo none || echo ipop)
  takeoff_run "$out/$1-takeoff-s$2" --preset randomized --set physics.contact_timeconst="$timeconst" \
    --set ga.generations=100 --set eval.nthread=1 --set optimizer.kind="$1" \
    --set optimizer.restarts="$restarts" --seed "$2"
}
export out timeconst
export -f stage_run takeoff_run stiff_run
for seed in $seeds; do printf '%s %s\n' cmaes "$seed" rcga "$seed"; done |
  xargs -P 2 -L 1 bash -c 'stiff_run "$@"' stiff_run
shopt -s nullglob
done_runs=("$out"/*-takeoff-s*/takeoff/result.json)
[ ${#done_runs[@]} -gt 0 ] && locustjump fidelity "${done_runs[@]%/takeoff/result.json}" --stage takeoff || [ $? -eq 1 ]
