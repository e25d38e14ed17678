#!/usr/bin/env bash
# Issue 16's pipeline for one seed, on the steerable locust: a take-off that turns on
# command (-1, 0, +1: aims of -30, 0, +30 degrees; mirrored turns, so that -1 is the
# mirror image of +1, and with average 0 jumps straight; 100 generations), a landing on it
# (30), a compose of the two (15; command 0, so it jumps straight on), then the
# goal-directed stages goal, light and follow on both skills (30 each, four fresh
# targets a generation, the best so far scored again on each generation's). CMA-ES, the
# robust preset (two worlds). The skills are warm-started from the shipped ones made
# steerable (--init-from pretrained) and the seeking ANNs from this seed's compose upper
# ANN (--init-from COMPOSE: the composed gait, going straight on), the light's from the
# goal's and the follow's from the light's, at optimizer.sigma0 = 0.2; the compose
# starts afresh. A goal stage warm-started from the
# shipped compose upper ANN instead never jumped: on the steerable skills that ANN
# chooses the take-off for good after the first jump, and the search settled on
# standing still (docs/results.md). The compose scores jumps (compose.fitness = jumps)
# longer than a quarter body length (compose.jump_floor_m), the strides that carry a
# locust to a target. Hours on 2 cores: it spans sessions. Each run resumes from its last
# checkpoint; run this again after an interruption and it goes on where it stopped.
# Then the gate and the evaluation on the unseen targets of each.
#
# usage: bash scripts/steering_pipeline.sh [SEED] [FOLDER] [MIRROR]
#        (default: 1, runs/steering, average: controller.mirror_turns)
set -euo pipefail
seed=${1:-1}
out=${2:-runs/steering}
mirror=${3:-average}
mkdir -p "$out"
common=(--preset robust --set controller.steering=split --set "controller.mirror_turns=$mirror"
  --set optimizer.kind=cmaes --set eval.nthread=1
  --set "takeoff.turn_commands=[-1.0,0.0,1.0]" --seed "$seed")
# shellcheck source=scripts/resumable.sh
source "$(dirname "$0")/resumable.sh"
stage() {  # run, stage, then train's own arguments
  local run=$1 name=$2
  shift 2
  stage_run "$run" "$name" "$@" "${common[@]}"
}
t="$out/takeoff-s$seed"
l="$out/landing-s$seed"
c="$out/compose-s$seed"
skill=(--set optimizer.sigma0=0.2 --init-from pretrained)
stage "$t" takeoff --set ga.generations=100 "${skill[@]}"
stage "$l" landing --takeoff "$t" --set ga.generations=30 "${skill[@]}"
stage "$c" compose --takeoff "$t" --landing "$l" --set ga.generations=15 --set compose.fitness=jumps \
  --set compose.jump_floor_m=0.038
seeking_runs "$out" "$seed" "$t" "$l" "$c" "${common[@]}"
locustjump fidelity "$t" "$l" "$c" "$out"/{goal,light,follow}-s"$seed" || true  # exit 1 names a failure; keep going
for task in goal light follow; do
  locustjump evaluate "$out/$task-s$seed"
done
