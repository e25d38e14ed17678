#!/usr/bin/env bash
# Issue 16's skills made to turn the body, not only the jump. The steering pipeline's
# take-off (scripts/steering_pipeline.sh) veers its jumps +-27 degrees but lands facing
# within 2 degrees of where it set off, and its turning jumps overturn once composed:
# with a steering rule in place of the seeking ANN (scripts/goal_oracle_probe.py) its
# compose reaches at most 3 of the goal's 20 evaluation targets (docs/results.md). So,
# for one seed: the take-off warm-started from that pipeline's, with the aim held
# against the flight and the torso's heading when it lands (takeoff.turn_of = both,
# 60 generations); a landing fitted to its three turns (landing.turn_commands, 30,
# warm-started from that pipeline's landing); a compose of the two at all three
# commands (compose.turn_commands, 15, from scratch, 1500 steps: the goal's trial);
# the steering rule's probe on that compose (oracle.txt); then goal, light and follow
# (seeking_runs), the gate and the evaluations. CMA-ES, the robust preset; hours on
# one core, resumable: run it again after an interruption and it goes on.
#
# usage: bash scripts/turning_pipeline.sh SEED FOLDER FROM
#        FROM: a steering pipeline's folder, with its finished takeoff-sSEED and landing-sSEED
#        (or a turning pipeline's); TURNING_SET: more train words for every stage, e.g.
#        "--set takeoff.body_heading_at=end --set takeoff.turn_tolerance_deg=45";
#        TURNING_INIT: more words for the two warm starts, e.g. "--init-any-physics" with
#        TURNING_SET="--set physics.foot_condim=4" (a condim-3 FROM)
set -euo pipefail
seed=$1
out=$2
from=$3
mkdir -p "$out"
turns="[-1.0,0.0,1.0]"
# shellcheck disable=SC2206  # TURNING_SET's words split on purpose
common=(--preset robust --set controller.steering=split --set controller.mirror_turns=average
  --set optimizer.kind=cmaes --set eval.nthread=1 --set "takeoff.turn_commands=$turns"
  --set takeoff.turn_of=both --seed "$seed" ${TURNING_SET:-})
# shellcheck disable=SC2206
init=(${TURNING_INIT:-})
# shellcheck source=scripts/resumable.sh
source "$(dirname "$0")/resumable.sh"
t="$out/takeoff-s$seed"
l="$out/landing-s$seed"
c="$out/compose-s$seed"
stage_run "$t" takeoff --set ga.generations=60 --set optimizer.sigma0=0.2 --init-from "$from/takeoff-s$seed" \
  ${init[@]+"${init[@]}"} "${common[@]}"
stage_run "$l" landing --takeoff "$t" --set ga.generations=30 --set optimizer.sigma0=0.2 \
  --set "landing.turn_commands=$turns" --init-from "$from/landing-s$seed" ${init[@]+"${init[@]}"} "${common[@]}"
stage_run "$c" compose --takeoff "$t" --landing "$l" --set ga.generations=15 --set compose.fitness=jumps \
  --set compose.jump_floor_m=0.038 --set compose.steps=1500 --set "compose.turn_commands=$turns" "${common[@]}"
[ -f "$out/oracle.txt" ] || python3 "$(dirname "$0")/goal_oracle_probe.py" "$c" > "$out/oracle.txt"
seeking_runs "$out" "$seed" "$t" "$l" "$c" "${common[@]}"
locustjump fidelity "$t" "$l" "$c" "$out"/{goal,light,follow}-s"$seed" || true  # exit 1 names a failure; keep going
for task in goal light follow; do
  locustjump evaluate "$out/$task-s$seed"
done
