#!/usr/bin/env bash
# Set up if needed, then run the whole test suite (pure-Python modules and the ROS 2 graph).
#   scripts/test.sh [PYTEST ARGS...]     e.g. scripts/test.sh -m "not ros"
set -eo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
"$ROOT/scripts/setup.sh"
# shellcheck disable=SC1091
source "$ROOT/scripts/env.sh"   # (DDS on loopback only)
# This run's own DDS domain (the graph tests' runs claim their own through run_scenario.sh).
export QUAD_PSMC_CACHE_DIR="${QUAD_PSMC_CACHE_DIR:-$ROOT/.cache/quad_psmc}"
echo "[test] ruff"
ruff check src test scripts
echo "[test] pytest"
python -m pytest "$@"
