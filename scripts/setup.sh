#!/usr/bin/env bash
# Installs Tessera's build dependencies (Debian 12 packages) when any is missing, then
# configures and builds the release preset. Idempotent: a second run only rebuilds.
set -euo pipefail
cd "$(dirname "$0")/.."
# --deps-only: install the packages and stop (the container build stage uses this).
DEPS_ONLY=0
[ "${1:-}" = "--deps-only" ] && DEPS_ONLY=1

PACKAGES=(
  build-essential cmake ninja-build pkg-config ccache git python3 python3-venv
  libembree-dev libopenimageio-dev openimageio-tools libopenexr-dev libpng-dev
  libgrpc++-dev protobuf-compiler-grpc libprotobuf-dev protobuf-compiler
  libtbb-dev libpugixml-dev libcli11-dev libspdlog-dev libfmt-dev nlohmann-json3-dev
  libgtest-dev libgmock-dev libbenchmark-dev libboost-math-dev libsqlite3-dev libssl-dev openssl
  libcpp-httplib-dev zlib1g-dev
)

# For the container tests and images (not needed inside an image's own build stage).
CONTAINER_PACKAGES=(podman runc catatonit iptables debootstrap uidmap podman-compose)
# The dashboard's browser test drives the system Chromium headless; the fuzz targets need
# clang's libFuzzer. Neither belongs in an image's build stage.
TEST_PACKAGES=(chromium clang-14 libclang-rt-14-dev)
[ "$DEPS_ONLY" = 1 ] || PACKAGES+=("${CONTAINER_PACKAGES[@]}" "${TEST_PACKAGES[@]}")

missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]}"
  SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  # apt uses whatever mirror the system is configured with; nothing is named here.
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

[ "$DEPS_ONLY" = 1 ] && exit 0

PRESET="${TESSERA_PRESET:-release}"
if [ ! -f "build/CMakeCache.txt" ] || [ "$PRESET" != release ]; then
  cmake --preset "$PRESET" >/dev/null
fi
BUILD_DIR=build
[ "$PRESET" = debug ] && BUILD_DIR=build-debug
[ "$PRESET" = asan ] && BUILD_DIR=build-asan
cmake --build "$BUILD_DIR" --parallel "$(nproc)"
