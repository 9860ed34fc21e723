#!/usr/bin/env bash
# The main job: set up if needed, fly a scenario with each implemented controller in the ROS 2
# graph (lockstep), record bags, and print the comparison table.
#   scripts/demo.sh [SCENARIO]      (default: helix)
set -eo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
"$ROOT/scripts/setup.sh"
# shellcheck disable=SC1091
source "$ROOT/scripts/env.sh"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
SCENARIO="${1:-helix}"
modes=()
for mode in dsmc nmpc psmc; do
  if python -c "import sys; from quad_psmc.controllers import controller_class as c; c(sys.argv[1])" "$mode" 2>/dev/null; then
    modes+=("$mode")
  else
    echo "[demo] mode $mode is not available in this build; skipped"
  fi
done
bags=()
for mode in "${modes[@]}"; do
  out="$ROOT/bags/demo-$SCENARIO-$mode"
  echo "[demo] $SCENARIO with $mode -> $out"
  "$ROOT/scripts/run_scenario.sh" "$SCENARIO" "$mode" --out "$out"
  bags+=("$out/bag")
done
echo
ros2 run quad_psmc analyze "${bags[@]}"
