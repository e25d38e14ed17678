# Sourced by the study scripts: train one stage of a run, or resume it, or skip it if done.
#
# usage: stage_run RUN STAGE ARGS...   (ARGS: locustjump train STAGE's, but --out and --quiet)
#        takeoff_run RUN ARGS...       (stage_run RUN takeoff ARGS...)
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
