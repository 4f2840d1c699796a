# Environment of the wire actuator testbed.  Source it from bash, from any directory:
#
#     make setup            # once: pinned venv + colcon build of src/
#     source setup.bash     # then: python, rclpy, wire_interfaces, wire-sim, ...
#
# It activates .venv, puts the venv prefix on AMENT_PREFIX_PATH (the ROS 2 wheels live
# there), sets LD_LIBRARY_PATH and _ROS_WHEELS_BOOTSTRAP_COMPLETE=1 so that the
# ros_wheels_bootstrapper .pth does not re-exec every Python process a second time,
# sources colcon's install/setup.bash and puts wire-sim on PATH.
# Safe to source twice and under `set -u` (nounset is lifted while third-party
# scripts run and restored afterwards).

_wire_root="$(builtin cd -P "$(dirname "${BASH_SOURCE[0]:-$0}")" >/dev/null 2>&1 && pwd)"
_wire_nounset=0
case $- in *u*) _wire_nounset=1; set +u ;; esac

# _wire_prepend VAR DIR: put DIR first in the colon list VAR unless it is already there
# (sourcing twice leaves the order that colcon's own scripts set up).
_wire_prepend() {
  local _v="${!1:-}"
  case ":$_v:" in
    *":$2:"*) ;;
    *) printf -v "$1" '%s' "$2${_v:+:$_v}" ;;
  esac
  export "$1"
}

_wire_rc=0
_wire_venv="$_wire_root/.venv"
if [ ! -f "$_wire_venv/bin/activate" ]; then
  echo "setup.bash: $_wire_venv does not exist; run 'make setup' in $_wire_root first" >&2
  _wire_rc=1
else
  . "$_wire_venv/bin/activate"

  # What ros_wheels_bootstrapper would compute: <prefix>/lib and site-packages/ros_*.libs.
  for _wire_d in "$_wire_venv"/lib/python3.*/site-packages/ros_*.libs; do
    [ -d "$_wire_d" ] && _wire_prepend LD_LIBRARY_PATH "$(builtin cd -P "$_wire_d" && pwd)"
  done
  _wire_prepend LD_LIBRARY_PATH "$_wire_venv/lib"
  export _ROS_WHEELS_BOOTSTRAP_COMPLETE=1

  # The ROS 2 wheels install their ament index into the venv prefix.
  _wire_prepend AMENT_PREFIX_PATH "$_wire_venv"

  if [ -f "$_wire_root/install/setup.bash" ]; then
    . "$_wire_root/install/setup.bash"
    # colcon's hooks do not put ament_python executables on PATH (they live in
    # install/<pkg>/lib/<pkg>, where `ros2 run` looks); wire-sim is the user's entry point.
    [ -d "$_wire_root/install/wire_bringup/lib/wire_bringup" ] &&
      _wire_prepend PATH "$_wire_root/install/wire_bringup/lib/wire_bringup"
  else
    echo "setup.bash: $_wire_root/install/setup.bash not found; run 'make setup' first" >&2
    _wire_rc=1
  fi

  # wire-sim finds the project's config/ (coefficient files, design inputs) from anywhere.
  export WIRE_SIM_CONFIG="${WIRE_SIM_CONFIG:-$_wire_root/config}"

  # One BLAS kernel on every x86-64 machine (AVX2, OpenBLAS's Haswell kernels; wheels pick one per
  # CPU otherwise): the H-infinity synthesis and the tunings are ill-conditioned near their optimum,
  # and give the committed coefficient files to the bit only with the same kernel (docs/hinf-design.md).
  if grep -qw avx2 /proc/cpuinfo 2>/dev/null && grep -qw fma /proc/cpuinfo 2>/dev/null; then
    export OPENBLAS_CORETYPE="${OPENBLAS_CORETYPE:-Haswell}"
  fi
  # And numpy's own loops at the same level (AVX2): on an AVX-512 machine numpy picks AVX-512
  # loops (powers, logarithms) whose last digits differ, unless the user chose numpy's features.
  if grep -qw avx512f /proc/cpuinfo 2>/dev/null && [ -z "${NPY_DISABLE_CPU_FEATURES:-}${NPY_ENABLE_CPU_FEATURES:-}" ]; then
    export NPY_DISABLE_CPU_FEATURES="X86_V4 AVX512_ICL AVX512_SPR"
  fi

  # Keep DDS discovery on this machine unless the user chose otherwise.
  export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
  hash -r 2>/dev/null
fi

[ "$_wire_nounset" = 1 ] && set -u
unset -f _wire_prepend
unset _wire_root _wire_venv _wire_d _wire_nounset
eval "unset _wire_rc; return $_wire_rc"
