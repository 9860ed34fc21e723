# shellcheck shell=bash
# Help texts that list what this build offers (sourced by the scripts' usage functions): the
# modes from the controller registry, the scenarios from config/scenarios/, the gain sets from
# config/controllers/, via `python -m quad_psmc.cli.registry` — never a typed list.

# usage_lists: set USAGE_MODES, USAGE_SCENARIOS, USAGE_GAIN_SETS (comma separated) and
# USAGE_RT_PRIORITY (run_scenario.sh's default real-time priority), USAGE_STUDY_SCENARIOS (the
# paper study's scenarios, analysis/claims.py), USAGE_REALISM (the realism profiles, config/realism/)
usage_lists() {
  local root lists
  root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
  USAGE_MODES="(run scripts/setup.sh first to list them)"
  USAGE_SCENARIOS="$USAGE_MODES" USAGE_GAIN_SETS="$USAGE_MODES" USAGE_RT_PRIORITY="(see ros/scheduling.py)"
  USAGE_STUDY_SCENARIOS="$USAGE_MODES" USAGE_REALISM="$USAGE_MODES"
  [ -x "$root/.venv/bin/python" ] || return 0
  # shellcheck disable=SC1091
  lists="$(source "$root/scripts/env.sh" >/dev/null 2>&1
           python -m quad_psmc.cli.registry modes scenarios gain-sets rt-priority study-scenarios realism --sep ', ' \
             2>/dev/null)" || return 0
  { read -r USAGE_MODES; read -r USAGE_SCENARIOS; read -r USAGE_GAIN_SETS; read -r USAGE_RT_PRIORITY
    read -r USAGE_STUDY_SCENARIOS; read -r USAGE_REALISM; } <<< "$lists"
}

# usage_wrap TEXT INDENT: TEXT wrapped to 96 columns, every line starting with INDENT
usage_wrap() {
  echo "$1" | fold -s -w $((96 - ${#2})) | sed "s/^/$2/; s/ *$//"
}
