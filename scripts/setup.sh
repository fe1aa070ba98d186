#!/usr/bin/env bash
# Set-up for a dev machine without ROS: .venv with pinned ROS 2 Jazzy wheels, the
# morphoarms_msgs interfaces built by rosidl into it, and this project installed editable.
# Called by `make setup`; each step is skipped when its inputs have not changed.
set -euo pipefail
# The repository root, found with bash alone (nothing else is assumed to be installed yet).
here=${BASH_SOURCE[0]}
[[ $here == */* ]] || here=./$here
cd "${here%/*}/.." || exit 1
ROOT=$PWD
VENV=$ROOT/.venv
BUILD=$VENV/build/morphoarms_msgs

die() { echo "make setup: $*" >&2; exit 1; }

PYTHON=${PYTHON:-}
if [ -z "$PYTHON" ]; then
  for candidate in python3.11 python3.12 python3.10 python3.13 python3; do
    if command -v "$candidate" >/dev/null 2>&1; then PYTHON=$candidate; break; fi
  done
fi
[ -n "$PYTHON" ] || die "no Python found: install Python 3.11 (for example 'apt-get install python3.11 python3.11-venv')."
"$PYTHON" -c 'import sys; sys.exit(0 if (3, 10) <= sys.version_info[:2] <= (3, 13) else 1)' \
  || die "$PYTHON is $("$PYTHON" -V 2>&1); the ros-jazzy-* wheels need CPython 3.10 to 3.13: install Python 3.11."
"$PYTHON" -c 'import venv, ensurepip' 2>/dev/null \
  || die "$PYTHON cannot create virtual environments: install its venv module (for example 'apt-get install python3.11-venv')."
[ "$(uname -m)" = x86_64 ] \
  || die "the ros-jazzy-* wheels exist for x86_64 only; on $(uname -m) (a Raspberry Pi) install ROS 2 Jazzy from apt and use colcon, see README.md."
command -v cmake >/dev/null 2>&1 || die "cmake not found: install CMake 3.16 or newer (for example 'apt-get install cmake')."
command -v cc >/dev/null 2>&1 || command -v gcc >/dev/null 2>&1 \
  || die "no C compiler found: install gcc and g++ (for example 'apt-get install build-essential')."
command -v c++ >/dev/null 2>&1 || command -v g++ >/dev/null 2>&1 \
  || die "no C++ compiler found: install g++ (for example 'apt-get install g++')."

# A digest of the files a step depends on; the step reruns when it changes.
digest() { cat "$@" | sha256sum | cut -c1-16; }
stamp_ok() { [ -f "$VENV/.stamp-$1" ] && [ "$(cat "$VENV/.stamp-$1")" = "$2" ]; }
stamp() { echo "$2" > "$VENV/.stamp-$1"; }

if [ ! -x "$VENV/bin/python" ]; then
  echo "==> creating $VENV with $("$PYTHON" -V)"
  "$PYTHON" -m venv "$VENV"
  # colcon must not mistake the ROS packages inside the venv for workspace packages.
  touch "$VENV/COLCON_IGNORE"
fi
PIP=("$VENV/bin/python" -m pip --disable-pip-version-check)

deps_key=$(digest requirements/dev.txt requirements/constraints.txt)
if ! stamp_ok deps "$deps_key"; then
  echo "==> installing pinned ROS 2 Jazzy wheels and tools (requirements/dev.txt)"
  "${PIP[@]}" install --quiet -c requirements/constraints.txt -r requirements/dev.txt 2>&1 \
    | grep -v "is ignored: it is neither a file nor a directory" || true
  "$VENV/bin/python" -c 'import rclpy, serial, rosbags, yaml' \
    || die "the ROS 2 wheels did not install; see the pip output above."
  stamp deps "$deps_key"
fi

msgs_key=$(digest morphoarms_msgs/CMakeLists.txt morphoarms_msgs/package.xml morphoarms_msgs/*/*.msg morphoarms_msgs/*/*.srv morphoarms_msgs/*/*.action <<<"$deps_key")
if ! stamp_ok msgs "$msgs_key"; then
  echo "==> building morphoarms_msgs with rosidl into $VENV (about 25 s)"
  rm -rf "$BUILD"
  log=$VENV/build/morphoarms_msgs.log
  mkdir -p "$VENV/build"
  if ! { cmake -S morphoarms_msgs -B "$BUILD" -DCMAKE_INSTALL_PREFIX="$VENV" -DCMAKE_PREFIX_PATH="$VENV" \
          -DPython3_EXECUTABLE="$VENV/bin/python" -DBUILD_TESTING=OFF \
        && cmake --build "$BUILD" -j "$(nproc)" \
        && cmake --install "$BUILD"; } > "$log" 2>&1; then
    tail -n 30 "$log" >&2
    die "building morphoarms_msgs failed; the full log is $log."
  fi
  "$VENV/bin/python" -c 'import morphoarms_msgs.msg, morphoarms_msgs.srv, morphoarms_msgs.action' \
    || die "morphoarms_msgs built but does not import; see $log."
  stamp msgs "$msgs_key"
fi

# Interfaces a ROS install has and the wheels lack (third_party/README.md): tf2_msgs, for
# /tf and /tf_static. Built like morphoarms_msgs, unless the venv has it already.
for pkg in tf2_msgs; do
  src=third_party/$pkg
  pkg_key=$(digest "$src/CMakeLists.txt" "$src/package.xml" "$src"/msg/*.msg <<<"$deps_key")
  stamp_ok "$pkg" "$pkg_key" && continue
  if [ -f "$VENV/.stamp-$pkg" ] || ! "$VENV/bin/python" -c "import $pkg.msg" 2>/dev/null; then
    echo "==> building $pkg (public definitions, third_party/) with rosidl into $VENV (about 25 s)"
    build=$VENV/build/$pkg
    log=$VENV/build/$pkg.log
    rm -rf "$build"
    mkdir -p "$VENV/build"
    if ! { cmake -S "$src" -B "$build" -DCMAKE_INSTALL_PREFIX="$VENV" -DCMAKE_PREFIX_PATH="$VENV" \
            -DPython3_EXECUTABLE="$VENV/bin/python" -DBUILD_TESTING=OFF \
          && cmake --build "$build" -j "$(nproc)" \
          && cmake --install "$build"; } > "$log" 2>&1; then
      tail -n 30 "$log" >&2
      die "building $pkg failed; the full log is $log."
    fi
    "$VENV/bin/python" -c "import $pkg.msg" || die "$pkg built but does not import; see $log."
  fi
  stamp "$pkg" "$pkg_key"
done

project_key=$(digest pyproject.toml <<<"$deps_key")
if ! stamp_ok project "$project_key"; then
  echo "==> installing this project editable (morphoarms_ros, firmware_bridge)"
  "${PIP[@]}" install --quiet --no-deps --no-build-isolation -e . 2>&1 \
    | grep -v "is ignored: it is neither a file nor a directory" || true
  "$VENV/bin/python" -c 'import morphoarms_ros, firmware_bridge' || die "the project did not install."
  stamp project "$project_key"
fi
# The operator station's browser tests drive Debian's chromium through chromium-driver.
if ! command -v chromium >/dev/null 2>&1 || ! command -v chromedriver >/dev/null 2>&1; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "==> installing chromium and chromium-driver (apt) for the station's browser tests"
    { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium chromium-driver; } \
      > "$VENV/apt-chromium.log" 2>&1 \
      || die "installing chromium failed; see $VENV/apt-chromium.log."
  else
    echo "==> note: the station's browser tests need chromium and chromium-driver: 'sudo apt-get install chromium chromium-driver'" >&2
  fi
fi
echo "==> set-up complete: $VENV"
