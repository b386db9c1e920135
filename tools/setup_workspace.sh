#!/usr/bin/env bash
# Bring the workspace up to date: virtual environment, pinned wheels, CMake path fix, colcon build.
# Idempotent and quick when nothing changed. Each step records a stamp only after it succeeded, so a
# failed run never leaves a state that the next run trusts.
set -euo pipefail

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
VENV="$ROOT/.venv"
TOOLS="$ROOT/tools"
PACKAGES=(compliant_arm_msgs compliant_arm_control compliant_arm_sim compliant_arm_analysis)

say() { printf '[setup] %s\n' "$*"; }
fail() { printf '[setup] ERROR: %s\n' "$1" >&2; [ -n "${2:-}" ] && printf '[setup] fix: %s\n' "$2" >&2; exit 1; }

hash_of() { cat "$@" | sha256sum | cut -c1-16; }

check_tools() {
  command -v cmake >/dev/null || fail "cmake is missing (needed to build compliant_arm_msgs)." \
    "apt-get install cmake   (or: pip install cmake)"
  command -v cc >/dev/null || command -v gcc >/dev/null || fail "no C compiler found (rosidl generates C code)." \
    "apt-get install build-essential"
  command -v c++ >/dev/null || command -v g++ >/dev/null || fail "no C++ compiler found (rosidl generates C++ code)." \
    "apt-get install g++"
}

pick_python() {
  local py=${PYTHON:-python3}
  command -v "$py" >/dev/null || fail "$py not found." "install CPython 3.10-3.13 or set PYTHON=/path/to/python3"
  local ver
  ver=$("$py" -c 'import sys; print("%d.%d" % sys.version_info[:2])')
  case "$ver" in
    3.10|3.11|3.12|3.13) ;;
    *) if [ -z "${ROS_JAZZY:-}" ]; then
         fail "Python $ver has no ROS 2 Jazzy wheels (they exist for CPython 3.10-3.13)." \
           "set PYTHON=python3.12 (or 3.10/3.11/3.13), or use a full Jazzy install in /opt/ros/jazzy"
       fi ;;
  esac
  echo "$py"
}

make_venv() {
  local py=$1 extra=() reqs=("$TOOLS/requirements-tools.txt")
  [ -z "${ROS_JAZZY:-}" ] && reqs+=("$TOOLS/requirements.txt")
  # On a full Jazzy install the venv sees the system's rclpy and message packages.
  [ -n "${ROS_JAZZY:-}" ] && extra=(--system-site-packages)
  local want
  want=$(hash_of "${reqs[@]}" "$TOOLS/constraints.txt")
  if [ -f "$VENV/.installed" ] && [ "$(cat "$VENV/.installed")" = "$want" ]; then
    return
  fi
  rm -f "$VENV/.installed"
  if [ ! -x "$VENV/bin/python" ]; then
    say "creating the virtual environment in .venv"
    "$py" -m venv "${extra[@]}" "$VENV" || fail "could not create a virtual environment with $py." \
      "apt-get install python3-venv"
  fi
  say "installing pinned Python packages (first run: about a minute)"
  local args=()
  for r in "${reqs[@]}"; do args+=(-r "$r"); done
  "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check "${args[@]}" -c "$TOOLS/constraints.txt" \
    || fail "pip install failed (see above)." "check that PyPI is reachable; then run 'make setup' again"
  echo "$want" > "$VENV/.installed"
}

fix_cmake_paths() {
  # The wheels' CMake export files name include dirs of their build host; point them at this venv.
  [ -n "${ROS_JAZZY:-}" ] && return
  local inc npinc files
  inc=$("$VENV/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')
  npinc=$("$VENV/bin/python" -c 'import numpy; print(numpy.get_include())')
  files=$(grep -rl '/opt/python/' "$VENV"/share/*/cmake/ 2>/dev/null || true)
  [ -z "$files" ] && return
  say "rewriting build-host paths in $(echo "$files" | wc -l) CMake export files"
  # shellcheck disable=SC2086
  sed -i -E \
    -e "s#/opt/python/cp3[0-9]+-cp3[0-9]+/lib/python3\.[0-9]+/site-packages/numpy/_core/include#${npinc}#g" \
    -e "s#/opt/python/cp3[0-9]+-cp3[0-9]+/include/python3\.[0-9]+#${inc}#g" $files
}

build_workspace() {
  local stamp="$ROOT/install/.built" want
  # One build at a time: parallel `make test`/`./run` calls in one checkout wait here.
  mkdir -p "$ROOT/log"
  exec 9>"$ROOT/log/.build.lock"
  flock 9
  want=$(cd "$ROOT" && find "${PACKAGES[@]}" -type f \( -name '*.py' -o -name '*.msg' -o -name '*.xml' \
    -o -name '*.txt' -o -name '*.yaml' -o -name '*.cfg' -o -name '*.json' \) -not -path '*/__pycache__/*' \
    -not -path '*/test/*' -print0 | sort -z | xargs -0 sha256sum | sha256sum | cut -c1-16)
  if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then
    return
  fi
  rm -f "$stamp"
  say "colcon build (${PACKAGES[*]})"
  (
    cd "$ROOT"
    # shellcheck disable=SC1091
    . "$VENV/bin/activate"
    if [ -n "${ROS_JAZZY:-}" ]; then
      set +u; . "$ROS_JAZZY/setup.bash"; set -u
    else
      export CMAKE_PREFIX_PATH="$VENV${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
      export AMENT_PREFIX_PATH="$VENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
    fi
    colcon --log-base log build --base-paths "${PACKAGES[@]}" --event-handlers console_cohesion- summary- \
      --cmake-args -DPython3_EXECUTABLE="$VENV/bin/python" -DBUILD_TESTING=OFF >"$ROOT/log/colcon-build.txt" 2>&1
  ) || { tail -40 "$ROOT/log/colcon-build.txt" >&2; fail "colcon build failed (log: log/colcon-build.txt)." \
          "fix the error above and run 'make setup' again"; }
  echo "$want" > "$stamp"
}

main() {
  mkdir -p "$ROOT/log"
  if [ -z "${ROS_JAZZY+x}" ] && [ -f /opt/ros/jazzy/setup.bash ]; then
    ROS_JAZZY=/opt/ros/jazzy
  fi
  [ -n "${ROS_JAZZY:-}" ] && say "using the ROS 2 install in $ROS_JAZZY"
  check_tools
  make_venv "$(pick_python)"
  fix_cmake_paths
  build_workspace
}

main "$@"
