# Source to enter the built workspace: venv, ROS underlay (when installed), the overlay, loopback-only DDS.
# Usage: . tools/env.sh
_ca_root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
if [ -f /opt/ros/jazzy/setup.bash ] && [ "${ROS_JAZZY-unset}" != "" ]; then
  set +u; . /opt/ros/jazzy/setup.bash; set -u 2>/dev/null || true
fi
. "$_ca_root/.venv/bin/activate"
if [ ! -f /opt/ros/jazzy/setup.bash ] || [ "${ROS_JAZZY-unset}" = "" ]; then
  export AMENT_PREFIX_PATH="$_ca_root/.venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
fi
# The overlay's setup scripts read unset variables; tolerate them while sourcing.
_ca_u=$(set +o | grep nounset); set +u
. "$_ca_root/install/setup.bash"
eval "$_ca_u"
# Loopback only: no multicast, peers on 127.0.0.1 only (rmw_fastrtps, Jazzy).
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_STATIC_PEERS=""
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-42}"
export PYTHONUNBUFFERED=1
# The project's own scripts (demo, soak, benchmarks, tests) import the runner modules in tools/.
export PYTHONPATH="$_ca_root/tools${PYTHONPATH:+:$PYTHONPATH}"
unset _ca_root _ca_u
