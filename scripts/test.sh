#!/usr/bin/env bash
# Set up if needed, then run the whole test suite (pure-Python modules and the ROS 2 graph).
#   scripts/test.sh [PYTEST ARGS...]     e.g. scripts/test.sh -m "not ros" -n 2   (arguments: one plain pytest run)
set -eo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
"$ROOT/scripts/setup.sh"
# shellcheck disable=SC1091
source "$ROOT/scripts/env.sh"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
# This run's own DDS domain (the graph tests' runs claim their own through run_scenario.sh).
export QUAD_PSMC_CACHE_DIR="${QUAD_PSMC_CACHE_DIR:-$ROOT/.cache/quad_psmc}"
echo "[test] ruff"
ruff check src test scripts
if [ "$#" -gt 0 ]; then
  echo "[test] pytest $*"
  exec python -m pytest "$@"
fi
# No arguments: the pure-Python tests on QUAD_PSMC_TEST_WORKERS pytest-xdist workers (default 2:
# 48 s instead of 87 s on this 2-core machine, same results; 0 = serial), then the ROS graph
# tests one at a time (each run takes its own DDS domain, but they want the CPU to themselves).
workers="${QUAD_PSMC_TEST_WORKERS:-2}"
xdist=()
[ "$workers" != 0 ] && xdist=(-n "$workers")
rc=0
echo "[test] pytest -m 'not ros' ${xdist[*]}"
python -m pytest -m "not ros" "${xdist[@]}" || rc=$?
echo "[test] pytest -m ros"
python -m pytest -m ros || rc=$((rc ? rc : $?))
exit "$rc"
