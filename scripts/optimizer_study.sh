#!/usr/bin/env bash
# Issue 13's optimiser comparison on every stage, in the randomized preset: beside each
# seed of a `locustjump study --preset randomized` (CMA-ES with IPOP restarts), the RCGA
# with its own restarts (the non-elites re-seeded after ga.restart_stagnation = 20
# generations without a new best) on each stage, at the preset's generations (150 / 30 /
# 15) and the same seed, so the same worlds each generation. Paired: the RCGA's landing
# learns on the study seed's take-off and its compose on the study seed's take-off and
# landing, so each stage's rows compare the two optimisers on the same frozen skills.
# A seed's runs start once the study has finished the stages they need. Each run resumes
# from its last checkpoint, so after an interruption run this again and it goes on where
# it stopped; finished runs are skipped. Then the comparison (scripts/compare_optimizers.py:
# best fitness at equal evaluations, jump metrics, the gate, best-so-far curves). About
# 1.4 h a seed on 2 cores, as a seed of the study.
#
# usage: bash scripts/optimizer_study.sh STUDY [FOLDER] [SEEDS]
#        (default: runs/optimizer-study, seeds "1 2 3 4 5"; OPTIMIZER_STUDY_SET: more
#        train words for every RCGA run, as the study had, e.g. "--set ga.generations=2")
set -euo pipefail
# shellcheck source=scripts/resumable.sh
source "$(dirname "$0")/resumable.sh"
study=${1:?usage: optimizer_study.sh STUDY [FOLDER] [SEEDS]}
out=${2:-runs/optimizer-study}
seeds=${3:-1 2 3 4 5}
mkdir -p "$out"
# shellcheck disable=SC2206  # the extra words split on purpose
rcga=(--preset randomized --set optimizer.kind=rcga --set optimizer.restarts=none ${OPTIMIZER_STUDY_SET:-})
compared=()
for seed in $seeds; do
  cmaes="$study/randomized-s$seed"
  [ -f "$cmaes/takeoff/result.json" ] || continue
  compared+=("$cmaes" "$out/rcga-takeoff-s$seed" "$out/rcga-landing-s$seed")
  stage_run "$out/rcga-takeoff-s$seed" takeoff "${rcga[@]}" --seed "$seed"
  stage_run "$out/rcga-landing-s$seed" landing --takeoff "$cmaes" "${rcga[@]}" --seed "$seed"
  [ -f "$cmaes/landing/result.json" ] || continue
  compared+=("$out/rcga-compose-s$seed")
  stage_run "$out/rcga-compose-s$seed" compose --takeoff "$cmaes" --landing "$cmaes" "${rcga[@]}" --seed "$seed"
done
[ ${#compared[@]} -gt 0 ] || { echo "optimizer_study.sh: no seed of $study has a finished take-off yet" >&2; exit 1; }
python3 "$(dirname "$0")/compare_optimizers.py" "$out/optimizers.png" "${compared[@]}" --json "$out/optimizers.json" \
  >"$out/optimizers.md"
cat "$out/optimizers.md"
