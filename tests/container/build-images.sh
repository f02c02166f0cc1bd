#!/usr/bin/env bash
# The container.images fixture: builds the worker and coordinator images of this ctest run on
# a local minimal Debian base (base-image.sh). The other container tests use them;
# container.images_remove removes them.
#
# The images hold the binaries this build tree made, the ones the rest of the suite tests,
# and are built by the shipped deploy/Dockerfile's runtime stages (BINARIES=prebuilt): the
# same runtime packages, user, entry point and ports as an image built from source, without
# a second compile of the tree inside a container.
#
# usage: build-images.sh REPO_DIR BUILD_BIN_DIR TAG [--from-source]
#   --from-source  compiles the programs in the Dockerfile's build stage instead, as a user's
#                  `podman build` does (several minutes on 2 cores).
# Fails with the reason where podman cannot run.
set -euo pipefail
REPO=$(cd "$1" && pwd)
BIN=$(cd "$2" && pwd)
TAG=$3
FROM_SOURCE=${4:-}
HERE=$(cd "$(dirname "$0")" && pwd)
source "$HERE/common.sh"
WORK=$(mktemp -d)
trap 'rm -rf "$WORK" "$(dirname "$CONTAINERS_CONF")"' EXIT

t0=$(date +%s)
BASE=$("$HERE/base-image.sh")
echo "base image: $BASE ($(( $(date +%s) - t0 ))s)"

CTX="$WORK/context"
mkdir -p "$CTX"
build_args=(--build-arg BASE_IMAGE="$BASE")
if [ "$FROM_SOURCE" = --from-source ]; then
  # A clean copy of the tree: what git tracks plus new unignored files.
  (cd "$REPO" && git ls-files -z --cached --others --exclude-standard | xargs -0 -I{} cp --parents {} "$CTX/" 2>/dev/null || true)
else
  mkdir -p "$CTX/deploy" "$CTX/prebuilt/bin"
  cp "$REPO/deploy/Dockerfile" "$CTX/deploy/"
  for b in tessera-worker tessera-coordinator; do
    [ -x "$BIN/$b" ] || { echo "FAIL: $BIN/$b is missing (build the tree first)"; exit 1; }
    cp "$BIN/$b" "$CTX/prebuilt/bin/"
    "$REPO/deploy/runtime-packages.sh" "$BIN/$b" > "$CTX/prebuilt/$b.packages" \
      || { echo "FAIL: cannot derive the runtime packages of $b"; exit 1; }
  done
  build_args+=(--build-arg BINARIES=prebuilt)
fi
[ -f "$CTX/deploy/Dockerfile" ] || { echo "FAIL: build context has no deploy/Dockerfile"; exit 1; }

# The .deb files setup.sh kept for the host (the same versions: base-image.sh gives the image
# this machine's apt sources) spare the image build their download; the image content is the
# same without them.
cache_args=()
if [ -d /var/cache/tessera/apt-archives ]; then
  cache_args+=(-v /var/cache/tessera/apt-archives:/var/cache/apt/archives)
elif [ -d /var/cache/apt/archives ]; then
  cache_args+=(-v /var/cache/apt/archives:/var/cache/apt/archives)
fi

t1=$(date +%s)
for target in coordinator worker; do
  podman build -q "${cache_args[@]}" "${build_args[@]}" -f "$CTX/deploy/Dockerfile" --target "$target" \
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
# Every library each program loads is in its image.
for pair in "$WORKER_IMAGE tessera-worker" "$COORD_IMAGE tessera-coordinator"; do
  set -- $pair
  out=$(podman run --rm --entrypoint "/usr/local/bin/$2" "$1" --help 2>&1 >/dev/null) \
    || { echo "$out" | tail -5; echo "FAIL: $2 does not start in image $1"; exit 1; }
done
