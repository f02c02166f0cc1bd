#!/usr/bin/env bash
# Container test (label `container`): builds the worker and coordinator images from a clean
# tree, runs a coordinator and two workers on a podman network, submits a job from the host
# CLI, checks the image equals a local render, kills one worker mid-job and checks the job
# still completes; then removes everything it created.
#
# usage: run.sh REPO_DIR BUILD_BIN_DIR
# exit 77 (ctest SKIP) only where podman cannot run at all.
set -euo pipefail
REPO=$(cd "$1" && pwd)
BIN=$(cd "$2" && pwd)
HERE=$(cd "$(dirname "$0")" && pwd)
SKIP=77

if ! command -v podman >/dev/null; then
  echo "SKIP: podman is not installed (scripts/setup.sh --containers installs it)"; exit $SKIP
fi
source "$HERE/podman-env.sh"
if ! podman info >/dev/null 2>&1; then
  echo "SKIP: podman cannot run here: $(podman info 2>&1 | tail -1)"; exit $SKIP
fi

TAG="t$$"
NET="tessera-net-$TAG"
WORK=$(mktemp -d)
started=()
cleanup() {
  set +e
  for c in "${started[@]}"; do podman rm -f -t 2 "$c" >/dev/null 2>&1; done
  podman network rm -f "$NET" >/dev/null 2>&1
  podman rmi -f "localhost/tessera-worker:$TAG" "localhost/tessera-coordinator:$TAG" >/dev/null 2>&1
  rm -rf "$WORK" "$(dirname "$CONTAINERS_CONF")"
}
trap cleanup EXIT

t0=$(date +%s)
BASE=$("$HERE/base-image.sh")
echo "base image: $BASE ($(( $(date +%s) - t0 ))s)"

# A clean tree: exactly the files git tracks (plus new, unignored ones), nothing built.
CTX="$WORK/context"
mkdir -p "$CTX"
(cd "$REPO" && git ls-files -z --cached --others --exclude-standard | xargs -0 -I{} cp --parents {} "$CTX/" 2>/dev/null || true)
[ -f "$CTX/deploy/Dockerfile" ] || { echo "FAIL: build context has no deploy/Dockerfile"; exit 1; }

# The build stage may reuse what this machine already has: the .deb files apt downloaded for
# the host build, and the host's compiler cache (paths made relative by CCACHE_BASEDIR).
# Both only save time; the image content is the same without them.
cache_args=()
[ -d /var/cache/apt/archives ] && cache_args+=(-v /var/cache/apt/archives:/var/cache/apt/archives)
ccache_dir=$(ccache -k cache_dir 2>/dev/null || true)
if [ -n "$ccache_dir" ] && [ -d "$ccache_dir" ]; then
  cache_args+=(-v "$ccache_dir:/ccache" --build-arg CCACHE_DIR=/ccache)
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
user=$(podman image inspect --format '{{.Config.User}}' "localhost/tessera-worker:$TAG")
[ "$user" = tessera ] || { echo "FAIL: worker image runs as '$user', not tessera"; exit 1; }

podman network create "$NET" >/dev/null
# Beyond loopback the coordinator refuses to run without tokens (issue 7): one per role.
CLIENT_TOKEN=$(openssl rand -hex 24)
WORKER_TOKEN=$(openssl rand -hex 24)
port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')
podman run -d --name "coord-$TAG" --network "$NET" --network-alias coordinator \
  -p "127.0.0.1:$port:7411" -e TESSERA_CLIENT_TOKEN="$CLIENT_TOKEN" \
  -e TESSERA_WORKER_TOKEN="$WORKER_TOKEN" "localhost/tessera-coordinator:$TAG" \
  --listen 0.0.0.0:7411 --state /var/lib/tessera/state --lease-ttl-ms 1500 >/dev/null
started+=("coord-$TAG")
for i in 1 2; do
  podman run -d --name "worker$i-$TAG" --network "$NET" -e TESSERA_WORKER_TOKEN="$WORKER_TOKEN" \
    "localhost/tessera-worker:$TAG" \
    --coordinator coordinator:7411 --threads 1 --name "w$i" --cache /var/lib/tessera/cache >/dev/null
  started+=("worker$i-$TAG")
done

export TESSERA_COORDINATOR="127.0.0.1:$port" TESSERA_CLIENT_TOKEN="$CLIENT_TOKEN"
for _ in $(seq 1 100); do "$BIN/tessera" workers >/dev/null 2>&1 && break; sleep 0.1; done

SCENE="$REPO/scenes/cbox/cbox-diffuse.xml"
ARGS=(--spp 8 --seed 3)
"$BIN/tessera" render "$SCENE" "${ARGS[@]}" --integrator direct_mis --threads 2 -o "$WORK/local.exr" >/dev/null

# Job 1: both workers, compared with the local render.
"$BIN/tessera" submit "$SCENE" "${ARGS[@]}" --integrator direct_mis --tile 32 --pass-spp 2 --wait -o "$WORK/farm.exr" >/dev/null
"$BIN/tessera" diff "$WORK/farm.exr" "$WORK/local.exr" --max-relmse 1e-10 \
  || { echo "FAIL: the farm image in containers differs from the local render"; exit 1; }

# Job 2: kill one worker container while the job runs; it must still complete.
job=$("$BIN/tessera" submit "$SCENE" --spp 32 --seed 4 --integrator direct_mis --tile 16 --pass-spp 4 | tail -1 | awk '{print $NF}')
sleep 1.5
podman kill "worker1-$TAG" >/dev/null
"$BIN/tessera" watch "$job" >/dev/null 2>&1 || true
state=$("$BIN/tessera" status "$job" --json | python3 -c 'import json,sys; print(json.load(sys.stdin).get("state",""))')
[ "$state" = done ] || [ "$state" = DONE ] || [ "$state" = JOB_STATE_DONE ] \
  || { echo "FAIL: job $job ended in state '$state' after a worker was killed"; exit 1; }

echo "container test passed in $(( $(date +%s) - t0 ))s"
