#!/usr/bin/env bash
# The container.images fixture's cleanup: removes the images of this ctest run (the layer
# cache stays, so that the next run builds quickly).
# usage: remove-images.sh REPO_DIR TAG
set -uo pipefail
REPO=$1 TAG=$2
source "$(dirname "$0")/common.sh"
podman rmi -f "$WORKER_IMAGE" "$COORD_IMAGE" >/dev/null 2>&1
rm -rf "$(dirname "$CONTAINERS_CONF")"
for i in "$WORKER_IMAGE" "$COORD_IMAGE"; do
  podman image exists "$i" && { echo "FAIL: image $i is still there"; exit 1; }
done
echo "removed $WORKER_IMAGE $COORD_IMAGE"
