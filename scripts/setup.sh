#!/usr/bin/env bash
# Installs the Debian 12 packages Tessera needs (only the missing ones), configures what the
# tests use, then configures and builds the release preset. Idempotent: a second run only
# rebuilds what changed.
#
#   scripts/setup.sh [--mode demo|test|fuzz] [TARGET...]
#   scripts/setup.sh --deps-only
#
#   --mode test (default)  every package, the container tests' podman networking
#                          (scripts/podman-network.sh), and every target: what scripts/test.sh runs.
#   --mode demo            the build packages only, and the programs the demo runs: tessera (with
#                          the module it loads), tessera-worker, tessera-coordinator.
#   --mode fuzz            test, plus clang-14 for fuzz/run.sh's libFuzzer build.
#   TARGET...              build only these targets (the mode still picks the packages).
#   --deps-only            the build packages and nothing else (the image build stage).
set -euo pipefail
cd "$(dirname "$0")/.."

MODE=test
DEPS_ONLY=0
TARGETS=()
while [ $# -gt 0 ]; do
  case "$1" in
    --deps-only) DEPS_ONLY=1 ;;
    --mode) MODE=${2:-}; shift ;;
    --mode=*) MODE=${1#--mode=} ;;
    -h|--help) sed -n '2,15p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    -*) echo "setup: unknown option $1 (see --help)" >&2; exit 2 ;;
    *) TARGETS+=("$1") ;;
  esac
  shift
done
case "$MODE" in
  demo|test|fuzz) ;;
  *) echo "setup: --mode is demo, test or fuzz, not '$MODE'" >&2; exit 2 ;;
esac

PACKAGES=(
  build-essential cmake ninja-build pkg-config ccache git python3 python3-venv
  libembree-dev libopenimageio-dev openimageio-tools libopenexr-dev libpng-dev
  libgrpc++-dev protobuf-compiler-grpc libprotobuf-dev protobuf-compiler
  libtbb-dev libpugixml-dev libcli11-dev libspdlog-dev libfmt-dev nlohmann-json3-dev
  libgtest-dev libgmock-dev libbenchmark-dev libboost-math-dev libsqlite3-dev libssl-dev openssl
  libcpp-httplib-dev zlib1g-dev libdeflate-dev libhwy-dev
)

# For the container tests and images (not needed inside an image's own build stage).
# netavark + aardvark-dns: name resolution between containers on a podman network, which
# the CNI backend of Debian's podman lacks without recommends (see scripts/podman-network.sh).
CONTAINER_PACKAGES=(podman runc catatonit iptables mmdebstrap uidmap podman-compose
  netavark aardvark-dns)
# The dashboard's browser test drives the system Chromium headless. Not for an image's
# build stage.
TEST_PACKAGES=(chromium clang-format-14 clang-tidy-14)
# fuzz/run.sh's libFuzzer build (the tests replay the harnesses without it).
FUZZ_PACKAGES=(clang-14 libclang-rt-14-dev)
if [ "$DEPS_ONLY" = 0 ]; then
  case "$MODE" in
    test) PACKAGES+=("${CONTAINER_PACKAGES[@]}" "${TEST_PACKAGES[@]}") ;;
    fuzz) PACKAGES+=("${CONTAINER_PACKAGES[@]}" "${TEST_PACKAGES[@]}" "${FUZZ_PACKAGES[@]}") ;;
  esac
fi

SUDO=""
[ "$(id -u)" -ne 0 ] && SUDO="sudo"
missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
t0=$(date +%s)
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]}"
  # apt uses whatever mirror the system is configured with; nothing is named here.
  $SUDO apt-get update -qq
  # The .deb files are kept in a folder of their own, which the container tests' image build
  # mounts (tests/container/build-images.sh) so that it does not download them again: some
  # Debian images (the official Docker ones among them) delete /var/cache/apt/archives/*.deb
  # after every install.
  archives=()
  if [ "$MODE" != demo ] && [ "$DEPS_ONLY" = 0 ]; then
    $SUDO mkdir -p /var/cache/tessera/apt-archives/partial
    archives=(-o Dir::Cache::Archives=/var/cache/tessera/apt-archives/)
  fi
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${archives[@]}" "${missing[@]}"
  echo "setup: ${#missing[@]} packages installed in $(( $(date +%s) - t0 )) s"
fi

[ "$DEPS_ONLY" = 1 ] && exit 0

if [ "$MODE" != demo ]; then
  $SUDO scripts/podman-network.sh
fi

PRESET="${TESSERA_PRESET:-release}"
BUILD_DIR=build
[ "$PRESET" = debug ] && BUILD_DIR=build-debug
[ "$PRESET" = asan ] && BUILD_DIR=build-asan
if [ ! -f "$BUILD_DIR/CMakeCache.txt" ] || [ "$PRESET" != release ]; then
  cmake --preset "$PRESET" >/dev/null
fi

if [ ${#TARGETS[@]} -eq 0 ] && [ "$MODE" = demo ]; then
  # The demo's programs and the module `tessera` loads (tessera depends on it).
  TARGETS=(tessera tessera-worker tessera-coordinator)
fi
target_args=()
[ ${#TARGETS[@]} -gt 0 ] && target_args=(--target "${TARGETS[@]}")
t0=$(date +%s)
cmake --build "$BUILD_DIR" --parallel "$(nproc)" "${target_args[@]}"
echo "setup: build (${TARGETS[*]:-all targets}) done in $(( $(date +%s) - t0 )) s"
