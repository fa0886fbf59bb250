# Source me: `source scripts/env.sh`. Activates the venv and sets what ROS 2 needs so the
# nodes can be run by hand (with `ros2 run` where the ROS 2 CLI exists, else the console
# scripts panda-sim, graspnet-detector, grasp-run-executor, grasp-run-start).
_gr_root="$(cd "$(dirname "${BASH_SOURCE[0]:-$0}")/.." && pwd)"
_gr_venv="${GRASPNET_ROS_VENV:-$_gr_root/.venv}"
if [ ! -x "$_gr_venv/bin/python" ]; then
  echo "env.sh: no venv at $_gr_venv; run scripts/setup.sh first" >&2
  return 1 2>/dev/null || exit 1
fi
# shellcheck disable=SC1091
source "$_gr_venv/bin/activate"
case ":${AMENT_PREFIX_PATH:-}:" in
  *":$_gr_venv:"*) ;;
  *) export AMENT_PREFIX_PATH="$_gr_venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}" ;;
esac
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
# A domain of its own keeps this stack away from other ROS 2 traffic on the network.
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-42}"
# Large shared-memory segments so whole point clouds travel without UDP fragmentation.
export FASTRTPS_DEFAULT_PROFILES_FILE="${FASTRTPS_DEFAULT_PROFILES_FILE:-$_gr_root/config/fastdds.xml}"
# Discovery on this machine only, unless the user asks for more (a real robot on the LAN).
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export GRASPNET_ROS_ROOT="$_gr_root"
unset _gr_root _gr_venv
