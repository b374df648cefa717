#!/usr/bin/env bash
# Set up this checkout: a virtual environment in .venv/ with pinned dependencies, then a
# colcon build of tlp_planner_interfaces and tlp_planner_ros into install/.
#
#   scripts/setup.sh [--bench] [--force] [--relock] [--quiet]
#
#   --bench   also install the benchmark peers (requirements/bench.txt)
#   --force   ignore the stamps: reinstall the dependencies and rebuild
#   --relock  resolve again without requirements/constraints.txt and rewrite it
#             (maintainers; needs the PyPI wheels mode, implies --bench)
#   --quiet   print nothing when everything is up to date
#
# Two modes:
#   * No ROS 2 sourced (ROS_DISTRO unset): ROS 2 Jazzy comes from PyPI wheels (CPython 3.11,
#     x86_64 Linux). The wheels' CMake files name the Python of the image they were built
#     in (/opt/python/cp311-cp311); this script rewrites that prefix inside .venv.
#   * A system ROS 2 sourced (ROS_DISTRO set): its rclpy, messages and build tools are used;
#     the venv (with --system-site-packages) only adds what no ROS package provides.
#
# Idempotent: stamps in .venv keyed on a hash of the requirements and of the build inputs
# make a second run with nothing changed take about a second. Long output goes to
# log/setup/*.log; on failure the tail is shown.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$ROOT/.venv"
REQ="$ROOT/requirements"
LOG_DIR="$ROOT/log/setup"
DEPS_STAMP="$VENV/.tlp-deps-stamp"
BENCH_STAMP="$VENV/.tlp-bench-stamp"
BUILD_STAMP="$VENV/.tlp-build-stamp"
MODE_FILE="$VENV/.tlp-mode"

BENCH=0
FORCE=0
RELOCK=0
QUIET=0
for arg in "$@"; do
  case "$arg" in
    --bench) BENCH=1 ;;
    --force) FORCE=1 ;;
    --relock) RELOCK=1; BENCH=1; FORCE=1 ;;
    --quiet) QUIET=1 ;;
    -h|--help) sed -n '2,23p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "setup.sh: unknown option '$arg' (see --help)" >&2; exit 2 ;;
  esac
done

say() { [ "$QUIET" = 1 ] || echo "[setup] $*" >&2; }
loud() { echo "[setup] $*" >&2; }
die() {
  echo "[setup] ERROR: $*" >&2
  exit 1
}

# run_logged NAME CMD...: run CMD with its output appended to log/setup/NAME.log; on failure
# show the log's tail and stop.
run_logged() {
  local name="$1"
  shift
  local log="$LOG_DIR/$name.log"
  mkdir -p "$LOG_DIR"
  {
    echo "=== $(date -u '+%Y-%m-%dT%H:%M:%SZ') $*"
  } >>"$log"
  if ! "$@" >>"$log" 2>&1 </dev/null; then
    echo "[setup] ERROR: '$name' step failed: $*" >&2
    echo "[setup] last lines of $log:" >&2
    grep -v 'is ignored' "$log" | tail -n 40 | sed 's/^/    /' >&2
    exit 1
  fi
}

hash_stdin() { sha256sum | cut -c1-64; }

COLCON_MAIN='import sys; from colcon_core.command import main; sys.argv[0] = "colcon"; sys.exit(main())'

# ---------------------------------------------------------------------------------------
# 1. What this machine has.
# ---------------------------------------------------------------------------------------
if [ -n "${ROS_DISTRO:-}" ]; then
  MODE="system-ros-$ROS_DISTRO"
else
  MODE="pypi-wheels"
fi
[ "$RELOCK" = 1 ] && [ "$MODE" != pypi-wheels ] && die "--relock needs the PyPI wheels mode (unset ROS_DISTRO)"

pick_python() {
  if [ -n "${TLP_PYTHON:-}" ]; then
    echo "$TLP_PYTHON"
  elif [ "$MODE" = pypi-wheels ]; then
    # The ROS 2 wheels on PyPI are CPython 3.11 builds.
    command -v python3.11 || command -v python3 || true
  else
    # A system ROS 2 is built for the system interpreter.
    if [ -x /usr/bin/python3 ]; then echo /usr/bin/python3; else command -v python3 || true; fi
  fi
}
PYTHON="$(pick_python)"

missing=()
if [ -z "$PYTHON" ] || ! "$PYTHON" -c 'import sys' >/dev/null 2>&1; then
  missing+=("Python 3 (python3.11 for the PyPI wheels; Debian: apt-get install python3)")
else
  PYVER="$("$PYTHON" -c 'import sys; print("%d.%d" % sys.version_info[:2])')"
  if ! "$PYTHON" -c 'import sys; sys.exit(sys.version_info < (3, 10))'; then
    missing+=("Python >= 3.10 ($PYTHON is $PYVER)")
  elif [ "$MODE" = pypi-wheels ] && [ "$PYVER" != 3.11 ]; then
    missing+=("CPython 3.11: the ROS 2 wheels on PyPI are built for 3.11 only ($PYTHON is $PYVER); install python3.11 and rerun (or set TLP_PYTHON), or source a ROS 2 install")
  fi
  if ! "$PYTHON" -c 'import venv, ensurepip' >/dev/null 2>&1; then
    missing+=("the venv module of $PYTHON (Debian: apt-get install python3-venv)")
  fi
  if ! "$PYTHON" -c 'import os, sys, sysconfig; sys.exit(not os.path.exists(os.path.join(sysconfig.get_paths()["include"], "Python.h")))' >/dev/null 2>&1; then
    missing+=("the Python headers (Python.h) of $PYTHON (Debian: apt-get install python3-dev)")
  fi
fi
command -v cc >/dev/null 2>&1 || command -v gcc >/dev/null 2>&1 || missing+=("a C compiler (Debian: apt-get install gcc)")
command -v c++ >/dev/null 2>&1 || command -v g++ >/dev/null 2>&1 || missing+=("a C++ compiler (Debian: apt-get install g++)")
command -v make >/dev/null 2>&1 || missing+=("make (Debian: apt-get install make)")
if command -v cmake >/dev/null 2>&1; then
  cmake_version="$(cmake --version | sed -n '1s/[^0-9]*\([0-9][0-9.]*\).*/\1/p')"
  if ! printf '%s\n3.16\n' "$cmake_version" | sort -V -C -r 2>/dev/null; then
    missing+=("cmake >= 3.16 (found $cmake_version)")
  fi
else
  missing+=("cmake (Debian: apt-get install cmake)")
fi
command -v git >/dev/null 2>&1 || missing+=("git (Debian: apt-get install git)")
if [ "$MODE" = pypi-wheels ]; then
  if [ "$(uname -s)" != Linux ] || [ "$(uname -m)" != x86_64 ]; then
    missing+=("x86_64 Linux: the ROS 2 wheels on PyPI are manylinux x86_64 builds (this is $(uname -s) $(uname -m)); source a ROS 2 install instead")
  fi
else
  if ! "$PYTHON" -c 'import rclpy' >/dev/null 2>&1; then
    missing+=("rclpy importable by $PYTHON although ROS_DISTRO=$ROS_DISTRO is set (source /opt/ros/$ROS_DISTRO/setup.bash, or unset ROS_DISTRO to use the PyPI wheels)")
  fi
  for pkg in ament_cmake rosidl_default_generators trajectory_msgs nav_msgs; do
    found=0
    IFS=: read -r -a prefixes <<<"${AMENT_PREFIX_PATH:-}"
    for p in "${prefixes[@]}"; do
      [ -e "$p/share/ament_index/resource_index/packages/$pkg" ] && found=1 && break
    done
    [ "$found" = 1 ] || missing+=("the ROS 2 package $pkg (apt-get install ros-$ROS_DISTRO-${pkg//_/-})")
  done
fi
if [ "${#missing[@]}" -gt 0 ]; then
  echo "[setup] ERROR: this machine lacks what the setup needs:" >&2
  for m in "${missing[@]}"; do echo "  - $m" >&2; done
  exit 1
fi

# ---------------------------------------------------------------------------------------
# 2. The virtual environment and the pinned dependencies.
# ---------------------------------------------------------------------------------------
if [ -d "$VENV" ]; then
  recreate=0
  if ! "$VENV/bin/python" -c 'import sys' >/dev/null 2>&1; then
    recreate=1
  elif [ "$(cat "$MODE_FILE" 2>/dev/null || true)" != "$MODE" ]; then
    recreate=1
  elif [ "$("$VENV/bin/python" -c 'import sys; print("%d.%d" % sys.version_info[:2])')" != "$PYVER" ]; then
    recreate=1
  fi
  if [ "$recreate" = 1 ]; then
    loud "recreating .venv (it was made for another interpreter or mode, or is broken)"
    rm -rf "$VENV"
  fi
fi
if [ ! -d "$VENV" ]; then
  loud "creating .venv with $PYTHON ($PYVER, mode $MODE)"
  venv_args=()
  [ "$MODE" != pypi-wheels ] && venv_args+=(--system-site-packages)
  run_logged venv "$PYTHON" -m venv "${venv_args[@]}" "$VENV"
  echo "$MODE" >"$MODE_FILE"
fi
VPY="$VENV/bin/python"
SITE="$("$VPY" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
PIP=("$VPY" -m pip --disable-pip-version-check --no-input)
PIP_INSTALL=("${PIP[@]}" install --progress-bar off)

# Inputs of the dependency install: the requirement files, this script and the interpreter.
deps_hash="$(
  {
    echo "$MODE $PYVER $(readlink -f "$PYTHON")"
    cat "${BASH_SOURCE[0]}"
    cat "$REQ"/ros-wheels.txt "$REQ"/python.txt "$REQ"/pip-only.txt
    cat "$REQ"/constraints.txt 2>/dev/null || true
  } | hash_stdin
)"

constraint_args=()
if [ "$RELOCK" = 0 ] && [ -f "$REQ/constraints.txt" ]; then
  if [ "$MODE" = pypi-wheels ]; then
    constraint_args=(-c "$REQ/constraints.txt")
  else
    # Beside a system ROS 2, numpy & co. come from the system: its rosidl-generated
    # extensions are built against them. Keep the pins of everything else.
    grep -viE '^(numpy|scipy|pyyaml|matplotlib|contourpy|pillow|kiwisolver|fonttools|cycler|pyparsing|python-dateutil|packaging|six|colcon|catkin-pkg|empy|lark|pytest|pluggy|iniconfig|flake8|pycodestyle|pyflakes|mccabe|pydocstyle|snowballstemmer|setuptools|docutils|ros-)' \
      "$REQ/constraints.txt" >"$VENV/constraints-system-ros.txt"
    constraint_args=(-c "$VENV/constraints-system-ros.txt")
  fi
fi

if [ "$FORCE" = 1 ] || [ "$(cat "$DEPS_STAMP" 2>/dev/null || true)" != "$deps_hash" ]; then
  rm -f "$DEPS_STAMP" "$BUILD_STAMP"
  if [ "$MODE" = pypi-wheels ]; then
    loud "installing pinned dependencies into .venv (ROS 2 Jazzy wheels, pin, highspy, ...; log: log/setup/pip.log)"
    run_logged pip "${PIP_INSTALL[@]}" "${constraint_args[@]}" \
      -r "$REQ/ros-wheels.txt" -r "$REQ/python.txt" -r "$REQ/pip-only.txt"
  else
    loud "installing pip-only dependencies beside ROS 2 $ROS_DISTRO (log: log/setup/pip.log)"
    extra=()
    # Only what the system lacks among the Python packages a ROS 2 install normally brings.
    while read -r module requirement; do
      "$VPY" -c "import $module" >/dev/null 2>&1 || extra+=("$requirement")
    done <<EOF
colcon_core colcon-common-extensions
catkin_pkg catkin-pkg
em empy
lark lark
numpy numpy
scipy scipy
yaml pyyaml
matplotlib matplotlib
pytest pytest
flake8 flake8
pydocstyle pydocstyle
EOF
    # Keep the pinned version of each of them.
    pinned=()
    for requirement in "${extra[@]}"; do
      pinned+=("$(grep -iE "^${requirement}==" "$REQ/python.txt" || echo "$requirement")")
    done
    run_logged pip "${PIP_INSTALL[@]}" "${constraint_args[@]}" -r "$REQ/pip-only.txt" "${pinned[@]}"
    if ! "$VPY" -c 'import ament_flake8, ament_pep257' >/dev/null 2>&1; then
      loud "note: ament_flake8/ament_pep257 missing; the lint tests need them" \
        "(apt-get install ros-$ROS_DISTRO-ament-flake8 ros-$ROS_DISTRO-ament-pep257, or rosdep install)"
    fi
  fi

  if [ "$MODE" = pypi-wheels ]; then
    # The wheels' exported CMake targets (and ament index entries) name the interpreter of
    # the image they were built in. Point them at this venv's interpreter instead.
    pyinc="$("$VPY" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')"
    esc() { printf '%s' "$1" | sed 's/[&|\\]/\\&/g'; }
    mapfile -t quirk_files < <(grep -rlIF '/opt/python/cp311-cp311' "$VENV/share" 2>/dev/null || true)
    if [ "${#quirk_files[@]}" -gt 0 ]; then
      say "rewriting the wheel build prefix /opt/python/cp311-cp311 in ${#quirk_files[@]} files under .venv/share"
      sed -i \
        -e "s|/opt/python/cp311-cp311/lib/python3\.11/site-packages|$(esc "$SITE")|g" \
        -e "s|/opt/python/cp311-cp311/include/python3\.11|$(esc "$pyinc")|g" \
        -e "s|/opt/python/cp311-cp311|$(esc "$VENV")|g" \
        "${quirk_files[@]}"
    fi
  fi

  if [ "$MODE" = pypi-wheels ]; then
    # Make the venv a colcon underlay: install/setup.bash then puts the wheels' prefix on
    # AMENT_PREFIX_PATH by itself (and colcon stops warning that it has no local_setup).
    cat >"$VENV/local_setup.sh" <<EOF
# Written by scripts/setup.sh: the ROS 2 wheels in this venv as an ament prefix.
case ":\${AMENT_PREFIX_PATH:-}:" in
  *":$VENV:"*) ;;
  *) export AMENT_PREFIX_PATH="$VENV\${AMENT_PREFIX_PATH:+:\$AMENT_PREFIX_PATH}" ;;
esac
EOF
    for shell in bash zsh; do
      printf '. "%s/local_setup.sh"\n' "$VENV" >"$VENV/local_setup.$shell"
    done
  fi

  if [ "$RELOCK" = 1 ]; then
    run_logged pip "${PIP_INSTALL[@]}" -r "$REQ/bench.txt"
    {
      echo "# Exact versions of every package in .venv (PyPI wheels mode, with --bench)."
      echo "# Written by 'scripts/setup.sh --relock'; edit the other requirement files instead."
      # Only what pip installed (some ROS wheels carry nested metadata of other names).
      "$VPY" -c 'import importlib.metadata as md
names = {}
for d in md.distributions():
    if (d.read_text("INSTALLER") or "").strip() == "pip":
        names[d.metadata["Name"].lower()] = "%s==%s" % (d.metadata["Name"], d.version)
for key in sorted(names):
    if key not in ("pip", "setuptools", "wheel"):
        print(names[key])'
    } >"$REQ/constraints.txt"
    loud "wrote requirements/constraints.txt ($(grep -vc '^#' "$REQ/constraints.txt") pins)"
    # The constraints file is an input of the stamp.
    deps_hash="$(
      {
        echo "$MODE $PYVER $(readlink -f "$PYTHON")"
        cat "${BASH_SOURCE[0]}"
        cat "$REQ"/ros-wheels.txt "$REQ"/python.txt "$REQ"/pip-only.txt "$REQ"/constraints.txt
      } | hash_stdin
    )"
    rm -f "$BENCH_STAMP"
  fi
  echo "$deps_hash" >"$DEPS_STAMP"
else
  say "dependencies up to date (.venv)"
fi

if [ "$BENCH" = 1 ]; then
  bench_hash="$({ echo "$deps_hash"; cat "$REQ/bench.txt"; } | hash_stdin)"
  if [ "$FORCE" = 1 ] && [ "$RELOCK" = 0 ] || [ "$(cat "$BENCH_STAMP" 2>/dev/null || true)" != "$bench_hash" ]; then
    loud "installing the benchmark peers (requirements/bench.txt; log: log/setup/pip.log)"
    run_logged pip "${PIP_INSTALL[@]}" "${constraint_args[@]}" -r "$REQ/bench.txt"
    echo "$bench_hash" >"$BENCH_STAMP"
  else
    say "benchmark peers up to date"
  fi
fi

# ---------------------------------------------------------------------------------------
# 3. colcon build of both packages.
# ---------------------------------------------------------------------------------------
# Inputs of the build. With --symlink-install, Python sources are linked, not copied, so
# only their names count (a new module or data file may need a new link); the contents of
# everything else that the build reads count in full.
build_hash="$(
  cd "$ROOT"
  {
    echo "$deps_hash"
    find . \( -path ./.venv -o -path ./build -o -path ./install -o -path ./log -o -path ./.git \
      -o -name __pycache__ -o -name '*.egg-info' -o -name .pytest_cache \) -prune -o -type f -print \
      | LC_ALL=C sort
    for f in package.xml setup.py setup.cfg; do [ ! -f "$f" ] || cat "$f"; done
    for d in resource config tlp_planner_interfaces; do
      [ ! -d "$d" ] || find "$d" -type f | LC_ALL=C sort | xargs -r cat
    done
    # compiled sources are built, not linked: their contents count
    find tlp_planner_ros -name '*.c' | LC_ALL=C sort | xargs -r cat
  } | hash_stdin
)"

if [ "$FORCE" = 0 ] && [ -f "$ROOT/install/setup.bash" ] \
    && [ "$(cat "$BUILD_STAMP" 2>/dev/null || true)" = "$build_hash" ]; then
  say "build up to date (install/)"
  exit 0
fi

loud "building tlp_planner_interfaces and tlp_planner_ros with colcon (log: log/setup/build.log)"
export VIRTUAL_ENV="$VENV"
export PATH="$VENV/bin:$PATH"
if [ "$MODE" = pypi-wheels ]; then
  export AMENT_PREFIX_PATH="$VENV"
  export CMAKE_PREFIX_PATH="$VENV"
fi
cd "$ROOT"
# --symlink-install leaves links to deleted files (a removed config/*.yaml, say) in build/
# and install/, where setup.py's glob would find them and fail; drop the dangling ones.
for d in build/tlp_planner_ros install/tlp_planner_ros; do
  [ ! -d "$d" ] || find "$d" -xtype l -delete
done
# colcon runs under the venv's interpreter in both modes, so that console scripts and
# `colcon test`'s pytest see the venv's packages.
run_logged build "$VPY" -c "$COLCON_MAIN" build \
  --symlink-install \
  --base-paths . tlp_planner_interfaces \
  --event-handlers console_cohesion+ desktop_notification- terminal_title- status- \
  --cmake-args -DPython3_EXECUTABLE="$VPY" -DBUILD_TESTING=OFF
echo "$build_hash" >"$BUILD_STAMP"
loud "ready: install/tlp_planner_interfaces, install/tlp_planner_ros"
