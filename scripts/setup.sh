#!/usr/bin/env bash
# Idempotent setup: Python venv (the ROS underlay on machines without ROS), then colcon build.
# On a native ROS 2 Jazzy install (/opt/ros/jazzy) its rclpy and ros2cli are used instead of wheels.
set -eo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
VENV="$ROOT/.venv"
PY="${PYTHON:-python3}"
STAMP="$VENV/.quad_psmc-requirements"
ROS_NATIVE="${QUAD_PSMC_ROS_DISTRO_DIR:-/opt/ros/jazzy}"

want_hash() { cat requirements.txt constraints.txt | sha256sum | cut -d' ' -f1; }

if [ -f "$ROS_NATIVE/setup.bash" ]; then
  echo "[setup] native ROS 2 found at $ROS_NATIVE: using its rclpy and ros2cli"
  # shellcheck disable=SC1091
  source "$ROS_NATIVE/setup.bash"
  NATIVE=1
else
  NATIVE=0
fi

STAMPED="$(cat "$STAMP" 2>/dev/null || true)"
if [ ! -x "$VENV/bin/python" ] || [ "$STAMPED" != "$(want_hash)-$NATIVE" ]; then
  # an existing venv of the same kind is updated in place (it may be a link to a shared one,
  # which `python -m venv` cannot re-create); a new one, or one of the other kind, is created
  if [ -x "$VENV/bin/python" ] && [ "${STAMPED##*-}" = "$NATIVE" ]; then
    echo "[setup] updating $VENV (requirements changed)"; MAKE_VENV=0
  else
    echo "[setup] creating $VENV"; MAKE_VENV=1
  fi
  if [ "$NATIVE" = 1 ]; then
    [ "$MAKE_VENV" = 0 ] || "$PY" -m venv --system-site-packages "$VENV"
    # ROS python packages come from /opt/ros; install the rest only.
    grep -v '^ros-jazzy-' requirements.txt > "$VENV/requirements-native.txt"
    "$VENV/bin/python" -m pip install -q -r "$VENV/requirements-native.txt" 2>&1 | { grep -v "is ignored: it is neither" || true; }
  else
    [ "$MAKE_VENV" = 0 ] || "$PY" -m venv "$VENV"
    "$VENV/bin/python" -m pip install -q --upgrade 'pip<27' 2>&1 | { grep -v "is ignored: it is neither" || true; }
    "$VENV/bin/python" -m pip install -q -r requirements.txt -c constraints.txt 2>&1 | { grep -v "is ignored: it is neither" || true; }
  fi
  want_hash | sed "s/\$/-$NATIVE/" > "$STAMP"
else
  echo "[setup] $VENV is up to date"
fi

# shellcheck disable=SC1091
source "$ROOT/scripts/env.sh" --no-workspace
cd "$ROOT"
mkdir -p "$ROOT/log"
echo "[setup] colcon build"
colcon build --symlink-install --event-handlers console_cohesion- summary- >/dev/null 2>"$ROOT/log/colcon-build.err" || {
  cat "$ROOT/log/colcon-build.err" >&2; echo "[setup] colcon build failed" >&2; exit 1; }
echo "[setup] done: source scripts/env.sh for a shell with ros2 and quad_psmc"
