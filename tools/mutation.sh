#!/usr/bin/env bash
# Mutation testing of the maths modules (mutmut): killed / survived per module and a score.
#   tools/mutation.sh [--jobs N] [--keep] [--show] [MODULE...]    e.g. tools/mutation.sh model dsmc
# Details: tools/mutation.py and docs/testing.md. Works from a clean clone (sets itself up).
set -eo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
[ -x "$ROOT/.venv/bin/python" ] || "$ROOT/scripts/setup.sh"
# shellcheck disable=SC1091
source "$ROOT/scripts/env.sh" --no-workspace
export QUAD_PSMC_CACHE_DIR="${QUAD_PSMC_CACHE_DIR:-$ROOT/.cache/quad_psmc}"
exec python "$ROOT/tools/mutation.py" "$@"
