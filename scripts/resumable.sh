# Sourced by the study scripts: train a take-off run, or resume it, or skip it if done.
#
# usage: takeoff_run RUN ARGS...   (ARGS: locustjump train takeoff's, but --out and --quiet)
takeoff_run() {
  local run=$1
  shift
  if [ -f "$run/takeoff/result.json" ]; then
    return
  elif [ -d "$run" ]; then
    locustjump resume "$run" --quiet >/dev/null
  else
    locustjump train takeoff "$@" --out "$run" --quiet >/dev/null
  fi
}
