# shellcheck shell=bash
# Source me: `source scripts/env.sh` gives a shell with ros2, the venv and the workspace on its paths.
# Safe under `set -u` (colcon's generated scripts are not, so they are sourced with -u off).
# Option --no-workspace: skip install/local_setup.bash (used by setup.sh before the first build).
_qp_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
_qp_u=0; case "$-" in *u*) _qp_u=1; set +u;; esac
_qp_native="${QUAD_PSMC_ROS_DISTRO_DIR:-/opt/ros/jazzy}"

# The workspace's config/ (Tables 1-2, scenarios) is read in place: new files need no rebuild.
export QUAD_PSMC_CONFIG_DIR="$_qp_root/config"
# DDS must never leave this machine.
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"

if [ -f "$_qp_native/setup.bash" ]; then
  # shellcheck disable=SC1091
  source "$_qp_native/setup.bash"
fi
if [ -x "$_qp_root/.venv/bin/python" ]; then
  export VIRTUAL_ENV="$_qp_root/.venv"
  case ":$PATH:" in *":$VIRTUAL_ENV/bin:"*) ;; *) export PATH="$VIRTUAL_ENV/bin:$PATH";; esac
  if [ ! -f "$_qp_native/setup.bash" ]; then
    # Wheel install: the venv is the ROS underlay. Set the library path once here so the
    # wheels' bootstrapper does not re-exec every python process (and native tools find the libs).
    _qp_sp="$(ls -d "$VIRTUAL_ENV"/lib/python3.*/site-packages | head -n1)"
    _qp_ld="$VIRTUAL_ENV/lib"
    for _qp_d in "$_qp_sp"/ros_*.libs; do [ -d "$_qp_d" ] && _qp_ld="$_qp_ld:$_qp_d"; done
    case ":${LD_LIBRARY_PATH:-}:" in *":$VIRTUAL_ENV/lib:"*) ;; *)
      export LD_LIBRARY_PATH="$_qp_ld${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}";; esac
    export _ROS_WHEELS_BOOTSTRAP_COMPLETE=1
    case ":${AMENT_PREFIX_PATH:-}:" in *":$VIRTUAL_ENV:"*) ;; *)
      export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}";; esac
  fi
fi
# No real ros2cli: provide the small part of it this project uses (ros2 run, ros2 pkg).
if ! command -v ros2 >/dev/null 2>&1 || [ "$(command -v ros2)" = "$_qp_root/scripts/ros2cli_shim/ros2" ]; then
  case ":$PATH:" in *":$_qp_root/scripts/ros2cli_shim:"*) ;; *)
    export PATH="$_qp_root/scripts/ros2cli_shim:$PATH";; esac
fi
case " $* " in *" --no-workspace "*) ;; *)
  # colcon's local_setup.bash runs a Python script (about 0.1 s): skipped when this shell has
  # sourced this workspace already (a script started from such a shell, e.g. run_scenario.sh)
  case ":${COLCON_PREFIX_PATH:-}:" in *":$_qp_root/install:"*) _qp_ws=1;; *) _qp_ws=0;; esac
  if [ "$_qp_ws" = 0 ] && [ -f "$_qp_root/install/local_setup.bash" ]; then
    # shellcheck disable=SC1091
    COLCON_CURRENT_PREFIX="$_qp_root/install" source "$_qp_root/install/local_setup.bash"
  fi;;
esac
[ "$_qp_u" = 1 ] && set -u
unset _qp_u _qp_native _qp_sp _qp_ld _qp_d _qp_root _qp_ws
