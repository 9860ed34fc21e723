#!/usr/bin/env bash
# The main job: set up if needed, fly the paper's case 2 (Dryden gusts) with DSMC, NMPC and PSMC
# in the ROS 2 graph (lockstep), and show what differs: table, figures, the paper's claims.
# Usage: scripts/demo.sh --help
set -eo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
DEMO_MODES=(dsmc nmpc psmc)
DEFAULT_SCENARIO=case2_square_wind
# shellcheck source=scripts/lib_usage.sh
source "$ROOT/scripts/lib_usage.sh"
usage() {
  usage_lists
  cat <<EOF
Fly scenarios with DSMC, NMPC and PSMC (tuned gains) in the lockstep ROS 2 graph, then print a
compact comparison table, the paths of the figures, and one sentence per claim of the paper that
these runs decide (verdicts computed by quad_psmc.analysis.claims, not typed).

usage: scripts/demo.sh [--out DIR] [SCENARIO ...]

  SCENARIO    default: $DEFAULT_SCENARIO (the paper's case 2: square at 1 m, Dryden gusts in
              10-30 s). A name or a path to a .yaml; several are flown one after the other
              (e.g. $DEFAULT_SCENARIO case3_helix_mismatch). Shipped:
$(usage_wrap "$USAGE_SCENARIOS" '              ')
  --out DIR   where the runs and figures go (default: bags)
  -h, --help  this text

Modes flown: ${DEMO_MODES[*]}, the paper's three (this build has: $USAGE_MODES);
a mode that cannot load here is skipped with a note. Runs go to DIR/demo-SCENARIO-MODE/,
figures to DIR/demo-SCENARIO/figures/. Sets itself up on first use (scripts/setup.sh).
One run with any mode: scripts/run_scenario.sh --help.
EOF
}

scenarios=() OUT=""
while [ $# -gt 0 ]; do
  case "$1" in
    -h|--help) usage; exit 0;;
    --out) OUT="${2:?--out needs a value}"; shift 2;;
    -*) echo "demo: unknown option '$1'" >&2; usage >&2; exit 2;;
    *) scenarios+=("$1"); shift;;
  esac
done
[ ${#scenarios[@]} -gt 0 ] || scenarios=("$DEFAULT_SCENARIO")

OUT="${OUT:-$ROOT/bags}"
mkdir -p "$OUT" && OUT="$(cd "$OUT" && pwd)"
cd "$ROOT"
"$ROOT/scripts/setup.sh"
# shellcheck disable=SC1091
source "$ROOT/scripts/env.sh"   # (DDS on loopback only)
t_start=$SECONDS

# the modes this build can load, of those the demo flies
mapfile -t modes < <(python -m quad_psmc.cli.registry loadable-modes --sep $'\n' | grep -Fx -f <(printf '%s\n' "${DEMO_MODES[@]}"))
[ ${#modes[@]} -gt 0 ] || { echo "demo: no controller available" >&2; exit 1; }

all_bags=()
for scen in "${scenarios[@]}"; do
  name="$(basename "${scen%.yaml}")"
  python -m quad_psmc.cli.scenario describe "$scen" --prefix "[demo] $name: " || exit 2
  for mode in "${modes[@]}"; do
    out="$OUT/demo-$name-$mode"
    echo "[demo] $name with $mode -> ${out#"$ROOT"/}"
    "$ROOT/scripts/run_scenario.sh" "$scen" "$mode" --out "$out"
    all_bags+=("$out/bag")
  done
done
echo
for scen in "${scenarios[@]}"; do
  name="$(basename "${scen%.yaml}")"
  bags=(); for mode in "${modes[@]}"; do bags+=("$OUT/demo-$name-$mode/bag"); done
  ros2 run quad_psmc analyze "${bags[@]}" --plot "$OUT/demo-$name/figures"
  echo
done
ros2 run quad_psmc analyze "${all_bags[@]}" --claims --no-table
echo
echo "[demo] done in $((SECONDS - t_start)) s (after set-up)"
