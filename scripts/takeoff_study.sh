#!/usr/bin/env bash
# Issue 13's last take-off question: does either optimiser, at the full budget (1000
# generations of 50, the paper's), find a converged take-off of 1 body length? The
# five-seed comparison (scripts/optimizer_study.sh) stopped at 150, with the best
# fitness still rising on 8 of 9 runs. Seeds 1-5 of CMA-ES and then of the RCGA, in
# the randomized preset as that comparison (CMA-ES with IPOP restarts, the RCGA
# without), one run at a time: a run already has both cores (eval.nthread = 0). About
# 110 minutes a run alone on this machine (6.5 s a generation, measured), 18 hours in
# all: it spans sessions. Each run
# resumes from its last checkpoint, so after an interruption run this again and it
# goes on where it stopped; finished runs are skipped. Then the gate of every
# finished run.
#
# usage: bash scripts/takeoff_study.sh [FOLDER] [SEEDS]
#        (default: runs/takeoff-study, seeds "1 2 3 4 5")
set -euo pipefail
# shellcheck source=scripts/resumable.sh
source "$(dirname "$0")/resumable.sh"
out=${1:-runs/takeoff-study}
seeds=${2:-1 2 3 4 5}
mkdir -p "$out"
full=(--preset randomized --set takeoff.generations=1000)
for kind in cmaes rcga; do
  restarts=$([ "$kind" = rcga ] && echo none || echo ipop)
  for seed in $seeds; do
    takeoff_run "$out/full-$kind-takeoff-s$seed" "${full[@]}" --set optimizer.kind="$kind" \
      --set optimizer.restarts="$restarts" --seed "$seed"
  done
done
shopt -s nullglob
done_runs=("$out"/full-*-takeoff-s*/takeoff/result.json)
[ ${#done_runs[@]} -gt 0 ] && locustjump fidelity "${done_runs[@]%/takeoff/result.json}" --stage takeoff || [ $? -eq 1 ]
