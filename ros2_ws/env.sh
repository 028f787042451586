# Environment of the project's workspace, for bash: `source ros2_ws/env.sh`.
# Puts the venv (ROS 2 Jazzy from PyPI) and the colcon install space on the paths, the node
# executables on PATH, and keeps DDS on the loopback interface unless the user chose otherwise.
# Safe to source before the workspace is built (then only the venv is set up).

_foa_ws=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
_foa_root=$(dirname "$_foa_ws")
_foa_venv="$_foa_root/.venv"

if [ ! -x "$_foa_venv/bin/python" ]; then
  echo "[env] no venv at $_foa_venv: run scripts/setup.sh (or make setup) first" >&2
  return 1 2>/dev/null || exit 1
fi

export VIRTUAL_ENV="$_foa_venv"
case ":$PATH:" in *":$_foa_venv/bin:"*) ;; *) export PATH="$_foa_venv/bin:$PATH" ;; esac

# The wheels make the venv an ament prefix (share/ament_index); keep it on both prefix paths.
case ":${AMENT_PREFIX_PATH:-}:" in *":$_foa_venv:"*) ;; *) export AMENT_PREFIX_PATH="$_foa_venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}" ;; esac
case ":${CMAKE_PREFIX_PATH:-}:" in *":$_foa_venv:"*) ;; *) export CMAKE_PREFIX_PATH="$_foa_venv${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}" ;; esac

# Set the library path here so that the wheels' bootstrapper does not re-exec every
# interpreter (toolchain.md item 8); the guard variable tells it the work is done.
_foa_pyver=$("$_foa_venv/bin/python" -c 'import sys; print("%d.%d" % sys.version_info[:2])' 2>/dev/null)
_foa_ld="$_foa_venv/lib"
for _d in "$_foa_venv/lib/python$_foa_pyver/site-packages"/ros_*.libs; do
  [ -d "$_d" ] && _foa_ld="$_foa_ld:$_d"
done
case ":${LD_LIBRARY_PATH:-}:" in *":$_foa_venv/lib:"*) ;; *) export LD_LIBRARY_PATH="$_foa_ld${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}" ;; esac
export _ROS_WHEELS_BOOTSTRAP_COMPLETE=1

# The colcon install space: PYTHONPATH, AMENT_PREFIX_PATH, LD_LIBRARY_PATH of the packages.
if [ -f "$_foa_ws/install/local_setup.bash" ]; then
  # colcon's scripts read unset variables: relax `set -u` around them, then restore it.
  case $- in *u*) _foa_nounset=1; set +u ;; *) _foa_nounset= ;; esac
  # shellcheck disable=SC1091
  source "$_foa_ws/install/local_setup.bash"
  [ -n "$_foa_nounset" ] && set -u
  # Node executables live in install/<pkg>/lib/<pkg> (where `ros2 run` looks); put them on PATH.
  for _d in "$_foa_ws"/install/*/lib/*; do
    case "$_d" in */lib/python*) continue ;; esac
    [ -d "$_d" ] || continue
    case ":$PATH:" in *":$_d:"*) ;; *) export PATH="$_d:$PATH" ;; esac
  done
elif [ -z "${FOA_ENV_QUIET:-}" ]; then
  echo "[env] workspace not built yet: run scripts/setup.sh (or make setup)" >&2
fi

# DDS stays on loopback unless the user already chose a discovery range.
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export FOA_ROOT="$_foa_root"
unset _foa_nounset _foa_ws _foa_root _foa_venv _foa_pyver _foa_ld _d
