#!/usr/bin/env bash
# The container.images fixture: builds the worker and coordinator images of this ctest run
# from a clean copy of the tree (what git tracks plus new unignored files), on a local
# debootstrap base. The other container tests use them; container.images_remove removes them.
#
# usage: build-images.sh REPO_DIR TAG      fails with the reason where podman cannot run.
set -euo pipefail
REPO=$(cd "$1" && pwd)
TAG=$2
HERE=$(cd "$(dirname "$0")" && pwd)
source "$HERE/common.sh"
WORK=$(mktemp -d)
trap 'rm -rf "$WORK" "$(dirname "$CONTAINERS_CONF")"' EXIT

t0=$(date +%s)
BASE=$("$HERE/base-image.sh")
echo "base image: $BASE ($(( $(date +%s) - t0 ))s)"

CTX="$WORK/context"
mkdir -p "$CTX"
(cd "$REPO" && git ls-files -z --cached --others --exclude-standard | xargs -0 -I{} cp --parents {} "$CTX/" 2>/dev/null || true)
[ -f "$CTX/deploy/Dockerfile" ] || { echo "FAIL: build context has no deploy/Dockerfile"; exit 1; }

# The build stage may reuse what this machine already has: the .deb files apt downloaded for
# the host build, and the host's compiler cache. ccache's direct mode keys entries by the
# absolute paths of sources and headers, so the tree is built at its host path (SRC_DIR):
# then what the host build just compiled is not compiled again. Both only save time; the
# image content is the same without them.
cache_args=()
# scripts/setup.sh keeps them in /var/cache/tessera/apt-archives.
if [ -d /var/cache/tessera/apt-archives ]; then
  cache_args+=(-v /var/cache/tessera/apt-archives:/var/cache/apt/archives)
elif [ -d /var/cache/apt/archives ]; then
  cache_args+=(-v /var/cache/apt/archives:/var/cache/apt/archives)
fi
ccache_dir=$(ccache -k cache_dir 2>/dev/null || true)
if [ -n "$ccache_dir" ] && [ -d "$ccache_dir" ]; then
  cache_args+=(-v "$ccache_dir:/ccache" --build-arg CCACHE_DIR=/ccache --build-arg SRC_DIR="$REPO")
fi

t1=$(date +%s)
for target in coordinator worker; do
  podman build -q "${cache_args[@]}" --build-arg BASE_IMAGE="$BASE" -f "$CTX/deploy/Dockerfile" --target "$target" \
    -t "localhost/tessera-$target:$TAG" "$CTX" >"$WORK/build-$target.log" 2>&1 \
    || { tail -40 "$WORK/build-$target.log"; echo "FAIL: image $target did not build"; exit 1; }
done
echo "images built in $(( $(date +%s) - t1 ))s"
for target in coordinator worker; do
  echo "image tessera-$target: $(podman image inspect --format '{{.Size}}' "localhost/tessera-$target:$TAG" | awk '{printf "%.1f MB", $1/1e6}')"
done
# The images run as a non-root user.
for i in "$WORKER_IMAGE" "$COORD_IMAGE"; do
  user=$(podman image inspect --format '{{.Config.User}}' "$i")
  [ "$user" = tessera ] || { echo "FAIL: image $i runs as '$user', not tessera"; exit 1; }
done
