# shellcheck shell=bash
# Source this file to work in the checkout's environment (after scripts/setup.sh):
#
#   . scripts/env.sh
#
# It activates .venv, puts the PyPI ROS 2 wheels on AMENT_PREFIX_PATH (when no system ROS 2
# is sourced), sources the colcon workspace in install/, puts the package's console scripts
# on PATH, keeps DDS discovery on this machine, and defines `colcon` as the venv's colcon.

_tlp_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
TLP_VENV="$_tlp_root/.venv"
if [ ! -f "$TLP_VENV/.tlp-mode" ] || [ ! -f "$_tlp_root/install/setup.bash" ]; then
  echo "scripts/env.sh: no environment yet; run $_tlp_root/scripts/setup.sh first" >&2
  unset _tlp_root
  return 1 2>/dev/null || exit 1
fi

# The activate scripts of venv and colcon read variables that may be unset.
case "$-" in *u*) _tlp_nounset=1; set +u ;; *) _tlp_nounset=0 ;; esac

# shellcheck disable=SC1091
. "$TLP_VENV/bin/activate"
if [ "$(cat "$TLP_VENV/.tlp-mode")" = pypi-wheels ]; then
  case ":${AMENT_PREFIX_PATH:-}:" in
    *":$TLP_VENV:"*) ;;
    *) export AMENT_PREFIX_PATH="$TLP_VENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}" ;;
  esac
fi
# shellcheck disable=SC1091
. "$_tlp_root/install/setup.bash"

[ "$_tlp_nounset" = 1 ] && set -u
unset _tlp_nounset

# The console scripts live where `ros2 run` looks for them (lib/<package>); put them on PATH
# too, since the PyPI wheels have no `ros2` command: tlp_demo, tlp_plan, tlp_planner_node.
case ":$PATH:" in
  *":$_tlp_root/install/tlp_planner_ros/lib/tlp_planner_ros:"*) ;;
  *) export PATH="$_tlp_root/install/tlp_planner_ros/lib/tlp_planner_ros:$PATH" ;;
esac

# Nodes started from this checkout talk to this machine only (Jazzy's discovery range).
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export TLP_ROOT="$_tlp_root"
unset _tlp_root

# colcon under the venv's interpreter (beside a system ROS 2 as well).
colcon() {
  "$TLP_VENV/bin/python" -c \
    'import sys; from colcon_core.command import main; sys.argv[0] = "colcon"; sys.exit(main())' "$@"
}
