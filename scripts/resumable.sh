# Sourced by the study scripts: train one stage of a run, or resume it, or skip it if done.
#
# usage: stage_run RUN STAGE ARGS...   (ARGS: locustjump train STAGE's, but --out and --quiet)
#        takeoff_run RUN ARGS...       (stage_run RUN takeoff ARGS...)
#        seeking_runs OUT SEED TAKEOFF LANDING START ARGS...
#                                      (issue 16's goal, light and follow runs, OUT/TASK-sSEED)
stage_run() {
  local run=$1 stage=$2
  shift 2
  if [ -f "$run/$stage/result.json" ]; then
    return
  elif [ -d "$run" ]; then
    locustjump resume "$run" --quiet >/dev/null
  else
    locustjump train "$stage" "$@" --out "$run" --quiet >/dev/null
  fi
}

takeoff_run() {
  local run=$1
  shift
  stage_run "$run" takeoff "$@"
}

# The goal-directed stages on frozen steerable skills, 30 generations each: the goal
# from START (a compose run: its upper ANN goes straight on), the light from the goal
# (a seeker that stops on it), the follow from the light. One world: four fresh targets
# a generation vary the trials already, and the best so far is scored again on each
# generation's (a lucky draw of easy targets does not keep it).
seeking_runs() {
  local out=$1 seed=$2 takeoff=$3 landing=$4 start=$5
  shift 5
  local task
  for task in goal light follow; do
    stage_run "$out/$task-s$seed" "$task" --takeoff "$takeoff" --landing "$landing" --set ga.generations=30 \
      --set worlds.count=1 --set optimizer.rescore_best=true --set optimizer.sigma0=0.2 --init-from "$start" "$@"
    start="$out/$task-s$seed"
  done
}
