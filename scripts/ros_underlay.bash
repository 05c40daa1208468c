# Source this where ROS 2 Jazzy comes from the ros-jazzy wheels of a venv instead of from
# /opt/ros (e.g. CI): `source scripts/ros_underlay.bash [VENV]` (default: this repository's
# .venv), then build or source a colcon workspace over it, as over /opt/ros/jazzy/setup.bash.
# Like that script it activates the underlay and puts its libraries on LD_LIBRARY_PATH, in a
# fixed order, marking the wheels' bootstrap as done: the bootstrapper would otherwise re-exec
# python with the paths in random order, and a workspace's libraries could lose to the venv's.
_underlay_venv="${1:-$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)/.venv}"
source "$_underlay_venv/bin/activate"
_underlay_libs=("$_underlay_venv/lib" "$_underlay_venv"/lib/python3*/site-packages/ros_*.libs)
LD_LIBRARY_PATH="$(IFS=:; echo "${_underlay_libs[*]}")${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
AMENT_PREFIX_PATH="$_underlay_venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export LD_LIBRARY_PATH AMENT_PREFIX_PATH _ROS_WHEELS_BOOTSTRAP_COMPLETE=1
unset _underlay_venv _underlay_libs
