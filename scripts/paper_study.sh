#!/usr/bin/env bash
# The paper protocol (issue: reproduce the paper) for seeds 1, 2 and 3, one after
# another: about 3 hours per seed on 2 cores (docs/performance.md). Each run resumes
# from its last checkpoint, so after an interruption run this again and it goes on
# where it stopped; finished runs are skipped. Then it prints the results tables.
#
# usage: bash scripts/paper_study.sh [FOLDER]   (default: runs)
set -euo pipefail
out=${1:-runs}
mkdir -p "$out"
for seed in 1 2 3; do
  run="$out/paper-s$seed"
  if [ -f "$run/compose/result.json" ]; then
    echo "$run: finished"
  elif [ -d "$run" ]; then
    locustjump resume "$run" --quiet >/dev/null
  else
    locustjump reproduce --preset paper --seed "$seed" --out "$run" --no-report --quiet >/dev/null
  fi
done
python3 "$(dirname "$0")/study_table.py" "$out"/paper-s1 "$out"/paper-s2 "$out"/paper-s3
