# Source this file (bash) to use the built workspace:  source tools/env.sh
# It activates the project venv, the colcon install space, and the suite's DDS default.
_pos_root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
# shellcheck disable=SC1091
source "$_pos_root/.venv/bin/activate"
# shellcheck disable=SC1091
source "$_pos_root/install/setup.bash"
# install/setup.bash rebuilds AMENT_PREFIX_PATH from the workspace alone; the wheels' prefix
# (the venv) must stay on it, or rclpy and the recorder cannot find the installed interfaces.
export AMENT_PREFIX_PATH="$AMENT_PREFIX_PATH:$_pos_root/.venv"
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
# The suite's executables by name (run_experiment, summarize, identify, export_foxglove, the
# nodes): install/<package>/lib/<package>/, where ros2 run looks for them.
for _pos_bin in "$_pos_root"/install/*/lib/*/; do
  case "$_pos_bin" in */python3*/) continue ;; esac
  PATH="${_pos_bin%/}:$PATH"
done
export PATH
unset _pos_bin
unset _pos_root
