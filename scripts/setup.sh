#!/usr/bin/env bash
# One-time (and idempotent) setup: Debian packages, .venv, Python dependencies, the
# grasp_interfaces and tf2_msgs message builds, the project itself and the ament index
# for `ros2 run`.
# A second run with nothing to do returns in a few seconds.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${GRASPNET_ROS_VENV:-$ROOT/.venv}"
PYTHON="${PYTHON:-python3.11}"
STAMPS="$VENV/.setup-stamps"
QUIET="${SETUP_QUIET:-0}"

step=""
trap 'rc=$?; [ $rc -ne 0 ] && echo "setup.sh: FAILED at step: $step (exit $rc)" >&2' EXIT
say() { [ "$QUIET" = 1 ] || echo "setup.sh: $*"; }
begin() { step="$1"; say "$1"; }

# Hash of the files a step depends on; a step re-runs only when its hash changes.
digest() { cat "$@" | sha256sum | cut -d' ' -f1; }
fresh() { [ -f "$STAMPS/$1" ] && [ "$(cat "$STAMPS/$1")" = "$2" ]; }
stamp() { mkdir -p "$STAMPS"; echo "$2" > "$STAMPS/$1"; }

begin "Debian packages"
DEBS=(cmake g++ make libusb-1.0-0 libgl1 libgomp1 util-linux chromium)  # util-linux: setpriv; chromium: the viewer's browser test
missing=()
for d in "${DEBS[@]}"; do
  dpkg -s "$d" >/dev/null 2>&1 || missing+=("$d")
done
if [ ${#missing[@]} -gt 0 ]; then
  say "installing ${missing[*]}"
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${missing[@]}" >/dev/null
fi

begin "virtual environment ($VENV)"
if [ ! -x "$VENV/bin/python" ]; then
  command -v "$PYTHON" >/dev/null || { echo "setup.sh: $PYTHON not found (the ROS 2 Jazzy wheels and torch 2.13.0 CPU need CPython 3.11); set PYTHON=..." >&2; exit 1; }
  "$PYTHON" -m venv "$VENV"
  "$VENV/bin/python" -m pip install -q --upgrade pip
fi
PIP=("$VENV/bin/python" -m pip install -q --disable-pip-version-check)

begin "Python dependencies (pyproject.toml)"
h=$(digest "$ROOT/pyproject.toml")
if ! fresh deps "$h"; then
  # Editable: the nodes run the code in this checkout.
  log="$VENV/pip-install.log"
  "${PIP[@]}" -e "$ROOT[msgbuild,test]" > "$log" 2>&1 \
    || { echo "setup.sh: pip install failed; see $log" >&2; tail -30 "$log" >&2; exit 1; }
  "$VENV/bin/python" -c "import rclpy, torch, pinocchio, ompl, ruckig, pybullet, open3d" > /dev/null 2>&1 \
    || { echo "setup.sh: the Python dependencies do not import" >&2; exit 1; }
  stamp deps "$h"
fi

# build_msgs PKG STAMP IMPORT: builds the rosidl package msg_defs/PKG in build/PKG with the
# wheels' ament_cmake + rosidl and installs it into the venv; re-runs only when its package
# files, interface files (msg/, srv/, action/) or the Python dependencies change.
build_msgs() {
  local pkg="$1" name="$2" check="$3"
  local src="$ROOT/msg_defs/$pkg" build="$ROOT/build/$pkg" f h
  local files=("$src/package.xml" "$src/CMakeLists.txt" "$ROOT/msg_defs/wheel_python_includes.cmake")
  for f in "$src"/msg/* "$src"/srv/* "$src"/action/*; do  # any folder may be absent
    if [ -f "$f" ]; then files+=("$f"); fi
  done
  h=$(digest "${files[@]}" "$STAMPS/deps")
  fresh "$name" "$h" && return 0
  rm -rf "$build"; mkdir -p "$build"
  # rosidl finds its generators through the ament index in the venv prefix.
  (export AMENT_PREFIX_PATH="$VENV" CMAKE_PREFIX_PATH="$VENV"
   cd "$build" \
    && cmake "$src" -DCMAKE_INSTALL_PREFIX="$VENV" \
         -DPython3_EXECUTABLE="$VENV/bin/python" -DBUILD_TESTING=OFF > cmake.log 2>&1 \
    && make -j"$(nproc)" > make.log 2>&1 && make install > install.log 2>&1) \
    || { echo "setup.sh: $pkg message build failed; logs in $build" >&2; tail -30 "$build"/*.log >&2; exit 1; }
  AMENT_PREFIX_PATH="$VENV" "$VENV/bin/python" -c "$check" \
    || { echo "setup.sh: $pkg built but does not import ($check); logs in $build" >&2; exit 1; }
  stamp "$name" "$h"
}

begin "grasp_interfaces messages (msg_defs/grasp_interfaces)"
build_msgs grasp_interfaces msgs "from grasp_interfaces.msg import BestGrasp; from grasp_interfaces.action import Pick"

# The wheels have no tf2_msgs; /tf and /tf_static need tf2_msgs/msg/TFMessage (README there).
begin "tf2_msgs messages (msg_defs/tf2_msgs)"
build_msgs tf2_msgs tf2_msgs "from tf2_msgs.msg import TFMessage"

# Nor control_msgs; the hand is driven by control_msgs/action/GripperCommand (README there).
begin "control_msgs GripperCommand (msg_defs/control_msgs)"
build_msgs control_msgs control_msgs "from control_msgs.action import GripperCommand"

begin "ament index for ros2 run"
"$VENV/bin/python" "$ROOT/scripts/install_ament_index.py" --prefix "$VENV"

# `ros2 launch graspnet_ros pick.launch.py` (where ROS 2's launch is installed) finds the
# launch file and config/ in share/graspnet_ros: links into this checkout, like the -e install.
begin "launch and config files for ros2 launch (share/graspnet_ros)"
"$VENV/bin/python" "$ROOT/scripts/install_ament_index.py" --prefix "$VENV" --share-from "$ROOT"

step=""
say "done. Run nodes by hand after: source scripts/env.sh"
