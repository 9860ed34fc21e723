#!/usr/bin/env bash
# Run one scenario in the ROS 2 node graph (no launch files) and analyse its bag: a thin caller of
# `python -m quad_psmc.cli.run_scenario` (installed with the package; `--help` lists the modes,
# scenarios and gain sets of this build). Run folders go to the workspace's bags/ by default.
set -eo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
source "$ROOT/scripts/lib_common.sh"; qp_ensure_setup "$ROOT"
# shellcheck disable=SC1091
source "$ROOT/scripts/env.sh"   # (DDS on loopback only)
exec python -m quad_psmc.cli.run_scenario --bags "$ROOT/bags" "$@"
