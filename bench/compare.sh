#!/usr/bin/env bash
# The one benchmark command: Tessera against Mitsuba 3 (relMSE against seconds, samples per
# CPU-second) and against raw Embree, plus the farm figures, in one run.
# Builds the release preset, installs Debian's libllvm19 when missing (Mitsuba's llvm_ad_rgb
# crashes with the LLVM 15 that may be present) and valgrind (the profile), makes the project
# venv with the pinned Mitsuba and matplotlib, then runs bench/compare/run.py (see its header
# for what it writes).
# usage: bench/compare.sh [--quick] [--docs] [--skip-farm | --farm-only | --profile-only]
#                         [--new-reference] [--out DIR]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
[ -f build/CMakeCache.txt ] || cmake --preset release >/dev/null
nice -n 10 cmake --build build -j2 >/dev/null

if ! dpkg-query -W -f='${Status}' libllvm19 2>/dev/null | grep -q "install ok installed"; then
  echo "compare: installing libllvm19"
  SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  # apt uses whatever mirror the system is configured with; nothing is named here.
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends libllvm19
fi
# The profile runs under callgrind.
if ! command -v valgrind >/dev/null; then
  echo "compare: installing valgrind"
  SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends valgrind \
    || echo "compare: valgrind could not be installed; the profile is left out"
fi
llvm="$(dpkg -L libllvm19 | grep -E '/libLLVM(-19)?\.so(\.[0-9.]+)?$' | head -1)"
[ -n "$llvm" ] || { echo "compare: libllvm19 is installed but its libLLVM.so was not found" >&2; exit 1; }
export DRJIT_LIBLLVM_PATH="$llvm"

py="$(scripts/venv.sh tools/mitsuba/requirements.txt tools/report/requirements.txt)"
exec nice -n 5 "$py" bench/compare/run.py --build "$root/build" "$@"
