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
ruff check src test scripts tools
if [ $# -gt 0 ]; then
  echo "[test] pytest $*"
  exec python -m pytest "$@"
fi
# The pure modules on both cores (pytest-xdist); the node graphs one at a time, since each graph
# already keeps both cores busy and the real-time tests need the machine's timing.
echo "[test] pytest: pure modules (-m 'not ros', 2 workers)"
python -m pytest -m "not ros" -n 2 -p no:cacheprovider
echo "[test] pytest: node graphs (-m ros)"
python -m pytest -m ros -p no:cacheprovider
