# shellcheck shell=bash
# Checks the scripts share (source me).

# qp_ensure_setup ROOT: run scripts/setup.sh unless the venv and the built workspace are there.
qp_ensure_setup() {
  [ -x "$1/.venv/bin/python" ] && [ -d "$1/install/quad_psmc" ] || "$1/scripts/setup.sh"
}
