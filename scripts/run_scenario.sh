#!/usr/bin/env bash
# Run one scenario in the ROS 2 node graph (no launch files) and analyse its bag.
# Usage: scripts/run_scenario.sh --help (its lists of modes and scenarios come from the
# controller registry and config/scenarios/, so they are always the current ones).
set -eo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
GRAPH_NODES="plant, trajectory, controller, recorder, wind, estimator"
# shellcheck source=scripts/lib_usage.sh
source "$ROOT/scripts/lib_usage.sh"
usage() {
  usage_lists
  cat <<EOF
Run one scenario in the ROS 2 node graph (no launch files) and analyse its bag.

usage: scripts/run_scenario.sh SCENARIO MODE [--seed N] [--out DIR] [--realtime] [--rt-priority N]
                               [--gain-set SET] [--realism PROFILE] [--param NODE:NAME:=VALUE ...]

  SCENARIO          a name from config/scenarios/ or a path to a .yaml; shipped:
$(usage_wrap "$USAGE_SCENARIOS" '                      ')
  MODE              the controller: $USAGE_MODES
  --seed N          the seed of the wind, the uncertainty and the sensor noise (default: the
                    scenario's)
  --out DIR         where the run goes (default: bags/<scenario>-<mode>-<seed>)
  --realtime        the plant on a 100 Hz wall clock instead of lockstep
  --rt-priority N   SCHED_FIFO priority of the plant and the controller, 0: the normal scheduler
                    (default: $USAGE_RT_PRIORITY where the system allows it (root, CAP_SYS_NICE,
                    ulimit -r), else 0, with a note in real time; lockstep results never depend
                    on it, only their speed)
  --gain-set SET    $USAGE_GAIN_SETS, or a path to a gain-set YAML (default: tuned)
  --realism PROFILE actuators, sensors and estimator (docs/realism.md): $USAGE_REALISM,
                    or a path to a profile YAML (default: the scenario's, else ideal)
  --param NODE:NAME:=VALUE
                    one ROS parameter of one node, e.g. --param controller:dsmc.saturate:=true
                    (NODE: $GRAPH_NODES)
  -h, --help        this text

Leaves DIR/bag/ (rosbag2, MCAP), DIR/metrics.json, DIR/params/ (the exact node parameters),
DIR/logs/ (one log per node) and DIR/scenario.yaml. Every process started here is stopped on
exit, Ctrl-C (exit 130) or a failing node (exit 1, naming it). Progress (simulated time,
real-time factor, ETA) is one live line on a terminal, else a line every 10 s
(QUAD_PSMC_PROGRESS=0: none).
EOF
}

SCENARIO="" MODE="" SEED="" OUT="" REALTIME="" GAINSET="" RTPRIO="" REALISM=""
GRAPH_PARAMS=()
while [ $# -gt 0 ]; do
  case "$1" in
    --seed) SEED="${2:?--seed needs a value}"; shift 2;;
    --out) OUT="${2:?--out needs a value}"; shift 2;;
    --realtime) REALTIME=1; shift;;
    --rt-priority) RTPRIO="${2:?--rt-priority needs a value}"; shift 2
      case "$RTPRIO" in *[!0-9]*) echo "run_scenario: --rt-priority must be an integer 0..98" >&2; exit 2;; esac;;
    --gain-set) GAINSET="${2:?--gain-set needs a value}"; shift 2;;
    --realism) REALISM="${2:?--realism needs a value}"; shift 2;;
    --param)
      case "${2:-}" in
        plant:*:=*|trajectory:*:=*|controller:*:=*|recorder:*:=*|wind:*:=*|estimator:*:=*) GRAPH_PARAMS+=("$2");;
        *) echo "run_scenario: --param needs NODE:NAME:=VALUE with NODE one of $GRAPH_NODES" >&2; exit 2;;
      esac; shift 2;;
    -h|--help) usage; exit 0;;
    -*) echo "run_scenario: unknown option '$1'" >&2; usage >&2; exit 2;;
    *) if [ -z "$SCENARIO" ]; then SCENARIO="$1"; elif [ -z "$MODE" ]; then MODE="$1";
       else echo "run_scenario: unexpected argument '$1'" >&2; exit 2; fi; shift;;
  esac
done
if [ -z "$SCENARIO" ] || [ -z "$MODE" ]; then usage >&2; exit 2; fi
case "$SEED" in ""|*[!0-9]*) [ -n "$SEED" ] && { echo "run_scenario: --seed must be a non-negative integer" >&2; exit 2; };; esac

source "$ROOT/scripts/lib_common.sh"; qp_ensure_setup "$ROOT"
# shellcheck disable=SC1091
source "$ROOT/scripts/env.sh"   # (DDS on loopback only)

name="$(basename "${SCENARIO%.yaml}")"
OUT="${OUT:-$ROOT/bags/$name-$MODE-${SEED:-0}}"
mkdir -p "$OUT/logs"
OUT="$(cd "$OUT" && pwd)"
rm -f "$OUT"/logs/* "$OUT/metrics.json"   # a previous run's logs, heartbeat and metrics

# shellcheck source=scripts/lib_graph.sh
source "$ROOT/scripts/lib_graph.sh"
graph_claim_domain
echo "$ROS_DOMAIN_ID" > "$OUT/logs/ros_domain_id"

extra=()
[ -n "$SEED" ] && extra+=(--seed "$SEED")
[ -n "$REALTIME" ] && extra+=(--realtime)
[ -n "$RTPRIO" ] && extra+=(--rt-priority "$RTPRIO")
[ -n "$GAINSET" ] && extra+=(--gain-set "$GAINSET")
[ -n "$REALISM" ] && extra+=(--realism "$REALISM")
nodes="$(python -m quad_psmc.cli.scenario prepare "$SCENARIO" --mode "$MODE" --out "$OUT" "${extra[@]}")" || exit 2

graph_start "$OUT" $nodes
graph_progress "$OUT" "$name/$MODE"
status=0
graph_wait "$OUT" || status=$?
if [ "$status" -eq 0 ]; then
  ros2 run quad_psmc analyze "$OUT/bag" --json "$OUT/metrics.json" --quiet || status=$?
fi
exit "$status"
