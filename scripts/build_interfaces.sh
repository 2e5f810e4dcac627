#!/usr/bin/env bash
# Build and install the csea_msgs interface package (msg_defs/csea_msgs) into a Python venv that
# already holds the pinned ROS 2 Kilted runtime wheels (requirements.txt), without a ROS install.
#
#   usage: bash scripts/build_interfaces.sh <venv> [build-requirements file]
#   (default requirements-build.txt, Kilted; Jazzy: requirements-build-jazzy.txt)
#
# Steps: check system tools -> pip install the pinned build wheels (requirements-build.txt) ->
# repoint the wheels' exported CMake files from the wheel builder's /opt/python/... include paths to
# this venv's Python and numpy headers -> cmake configure/build/install into the venv prefix.
# Idempotent: a re-run re-checks everything, rebuilds only what changed, and starts the build
# directory afresh when it was configured for another venv or source tree.
# On a machine with ROS 2 (Jazzy/Kilted) use colcon instead; see msg_defs/README.md.
set -euo pipefail

die() { echo "build_interfaces: ERROR: $*" >&2; exit 1; }
log() { echo "build_interfaces: $*"; }

[[ $# -eq 1 || $# -eq 2 ]] || die "usage: bash scripts/build_interfaces.sh <venv> [build-requirements file]"
[[ -d "$1" ]] || die "venv '$1' does not exist (create it first, e.g. make venv)"
VENV="$(cd "$1" && pwd -P)"
PY="$VENV/bin/python"
[[ -x "$PY" ]] || die "'$PY' not found: '$VENV' is not a Python venv"

REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd -P)"
SRC="$REPO/msg_defs/csea_msgs"
BUILD="$REPO/build/csea_msgs"
REQ="$(realpath -m "${2:-$REPO/requirements-build.txt}")"
[[ -f "$SRC/package.xml" && -f "$SRC/CMakeLists.txt" ]] || die "interface package not found at $SRC"
[[ -f "$REQ" ]] || die "$REQ not found"

start=$SECONDS

# --- 1. System tools (not installed by this script) ----------------------------------------------
missing=()
command -v cmake >/dev/null 2>&1 || missing+=(cmake)
command -v make >/dev/null 2>&1 || missing+=(make)
command -v cc >/dev/null 2>&1 || command -v gcc >/dev/null 2>&1 || missing+=(gcc)
command -v c++ >/dev/null 2>&1 || command -v g++ >/dev/null 2>&1 || missing+=(g++)
if [[ ${#missing[@]} -gt 0 ]]; then
    die "missing system tools: ${missing[*]}; install them with: apt-get install ${missing[*]}"
fi
cmake_ver="$(cmake --version | head -n1 | awk '{print $3}')"
if ! printf '3.16\n%s\n' "$cmake_ver" | sort -V -C; then
    die "cmake $cmake_ver is too old (need >= 3.16); apt-get install cmake"
fi
PY_INCLUDE="$("$PY" -c 'import sysconfig; print(sysconfig.get_path("include"))')"
[[ -f "$PY_INCLUDE/Python.h" ]] || die "Python headers not found at $PY_INCLUDE (Debian's python3: apt-get install python3-dev)"

# --- 2. Pinned build wheels ------------------------------------------------------------------------
log "installing build wheels from $(basename "$REQ")"
"$PY" -m pip install --quiet --disable-pip-version-check -r "$REQ"
NUMPY_INCLUDE="$("$PY" -c 'import numpy; print(numpy.get_include())')"
t_wheels=$SECONDS
"$PY" -c 'import catkin_pkg, em, lark, ament_package' \
    || die "build Python modules missing from the venv (catkin_pkg, empy, lark, ament_package)"

# --- 3. Repoint the wheels' CMake include paths (idempotent) ---------------------------------------
# The wheels' exported targets (e.g. std_msgs::std_msgs__rosidl_generator_py) list the wheel
# builder's /opt/python/<tag>/include/python3.X and .../site-packages/numpy/_core/include.
"$PY" - "$VENV/share" "$PY_INCLUDE" "$NUMPY_INCLUDE" <<'PYEOF'
import pathlib
import re
import sys

share, py_inc, np_inc = pathlib.Path(sys.argv[1]), sys.argv[2], sys.argv[3]
py_re = re.compile(r'/opt/python/[^/;"\s]+/include/python3\.[0-9]+')
np_re = re.compile(r'/opt/python/[^;"\s]*/site-packages/numpy/(?:_core|core)/include')
changed = 0
for path in sorted(share.rglob('*.cmake')):
    text = path.read_text(encoding='utf-8', errors='surrogateescape')
    if '/opt/python/' not in text:
        continue
    new = np_re.sub(np_inc, py_re.sub(py_inc, text))
    if new != text:
        path.write_text(new, encoding='utf-8', errors='surrogateescape')
        changed += 1
left = [str(p) for p in share.rglob('*.cmake')
        if '/opt/python/' in p.read_text(encoding='utf-8', errors='surrogateescape')]
if left:
    sys.exit('build_interfaces: ERROR: unhandled /opt/python paths remain in: ' + ', '.join(left))
print(f'build_interfaces: repointed include paths in {changed} CMake file(s)')
PYEOF

# --- 4. Configure, build, install ------------------------------------------------------------------
# A build tree configured for another venv or source tree caches that venv's package dirs: start over.
KEY="venv=$VENV python=$(readlink -f "$PY") src=$SRC"
if [[ -d "$BUILD" ]] && [[ "$(cat "$BUILD/.build_key" 2>/dev/null || true)" != "$KEY" ]]; then
    log "build tree was configured for another venv or source: removing $BUILD"
    rm -rf "$BUILD"
fi
mkdir -p "$BUILD"

export CMAKE_PREFIX_PATH="$VENV"
export AMENT_PREFIX_PATH="$VENV"
export PATH="$VENV/bin:$PATH"
unset PYTHONPATH

log "configuring ($SRC -> $BUILD)"
cmake -S "$SRC" -B "$BUILD" \
    -DCMAKE_INSTALL_PREFIX="$VENV" \
    -DPython3_EXECUTABLE="$PY" \
    -DPython3_FIND_VIRTUALENV=ONLY \
    -DBUILD_TESTING=OFF \
    -DCMAKE_BUILD_TYPE=Release >"$BUILD/configure.log" 2>&1 \
    || { tail -n 40 "$BUILD/configure.log" >&2; die "cmake configure failed (full log: $BUILD/configure.log)"; }
echo "$KEY" >"$BUILD/.build_key"
t_configure=$SECONDS

jobs="$(nproc 2>/dev/null || echo 2)"
log "building with $jobs job(s)"
cmake --build "$BUILD" --parallel "$jobs" >"$BUILD/build.log" 2>&1 \
    || { tail -n 40 "$BUILD/build.log" >&2; die "build failed (full log: $BUILD/build.log)"; }
cmake --install "$BUILD" >"$BUILD/install.log" 2>&1 \
    || { tail -n 40 "$BUILD/install.log" >&2; die "install failed (full log: $BUILD/install.log)"; }

# --- 5. Smoke check: the venv imports the new types without extra environment ---------------------
env -u AMENT_PREFIX_PATH -u CMAKE_PREFIX_PATH "$PY" -c '
from rclpy.serialization import serialize_message, deserialize_message
from csea_msgs.msg import ActuatorCommand
from csea_msgs.srv import ResetFault
m = ActuatorCommand(motor_torque=1.5, mode=ActuatorCommand.MODE_IMPEDANCE)
assert deserialize_message(serialize_message(m), ActuatorCommand) == m
' || die "csea_msgs was installed but does not import/serialize in $VENV"

log "csea_msgs installed into $VENV in $((SECONDS - start)) s" \
    "(wheels+checks $((t_wheels - start)) s, configure $((t_configure - t_wheels)) s," \
    "build+install+smoke $((SECONDS - t_configure)) s)"
