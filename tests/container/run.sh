#!/usr/bin/env bash
# Container test (label `container`): with the images of the container.images fixture, runs
# a coordinator and two workers on a podman network, submits a job from the host CLI, checks
# the image equals a local render, kills one worker mid-job and checks the job still
# completes; then removes everything it created.
#
# usage: run.sh REPO_DIR BUILD_BIN_DIR TAG
# Fails first, with the reason, where podman cannot run, the images are missing or names do
# not resolve on a podman network (common.sh).
set -euo pipefail
REPO=$(cd "$1" && pwd)
BIN=$(cd "$2" && pwd)
TAG=$3
HERE=$(cd "$(dirname "$0")" && pwd)
source "$HERE/common.sh"
require_images
require_name_resolution

RUN="r$$"
NET="tessera-net-$RUN"
WORK=$(mktemp -d)
started=()
cleanup() {
  set +e
  for c in "${started[@]}"; do podman rm -f -v -t 2 "$c" >/dev/null 2>&1; done
  podman network rm -f "$NET" >/dev/null 2>&1
  rm -rf "$WORK" "$(dirname "$CONTAINERS_CONF")"
}
trap cleanup EXIT
t0=$(date +%s)

podman network create "$NET" >/dev/null
port=$(free_port)
podman run -d --name "coord-$RUN" --network "$NET" --network-alias coordinator \
  -e TESSERA_CLIENT_TOKEN -e TESSERA_WORKER_TOKEN -p "127.0.0.1:$port:7411" "$COORD_IMAGE" \
  --listen 0.0.0.0:7411 --state /var/lib/tessera/state --lease-ttl-ms 1500 >/dev/null
started+=("coord-$RUN")
for i in 1 2; do
  podman run -d --name "worker$i-$RUN" --network "$NET" -e TESSERA_WORKER_TOKEN "$WORKER_IMAGE" \
    --coordinator coordinator:7411 --threads 1 --name "w$i" --cache /var/lib/tessera/cache \
    --debug-unit-delay-ms 10 >/dev/null
  started+=("worker$i-$RUN")
done

export TESSERA_COORDINATOR="127.0.0.1:$port"
wait_workers 2 || { show_logs "coord-$RUN" "worker1-$RUN" "worker2-$RUN"; exit 1; }

SCENE="$REPO/scenes/cbox/cbox-diffuse.xml"
ARGS=(--spp 8 --seed 3)
"$BIN/tessera" render "$SCENE" "${ARGS[@]}" --integrator direct_mis --threads 2 -o "$WORK/local.exr" >/dev/null

# Job 1: both workers, compared with the local render.
"$BIN/tessera" submit "$SCENE" "${ARGS[@]}" --integrator direct_mis --tile 32 --pass-spp 2 --wait -o "$WORK/farm.exr" >/dev/null
"$BIN/tessera" diff "$WORK/farm.exr" "$WORK/local.exr" --max-relmse 1e-10 \
  || { echo "FAIL: the farm image in containers differs from the local render"; exit 1; }

# Job 2: kill one worker container while the job runs; it must still complete.
job=$("$BIN/tessera" submit "$SCENE" --spp 32 --seed 4 --integrator direct_mis --tile 32 --pass-spp 4 | tail -1 | awk '{print $NF}')
# Killed once the job is under way and well before its end: 512 units, each delayed 10 ms.
job_field() { "$BIN/tessera" status "$job" --json | python3 -c "import json,sys; print(json.load(sys.stdin)['$1'])"; }
for _ in $(seq 1 100); do [ "$(job_field units_done)" -gt 0 ] && break; sleep 0.1; done
podman kill "worker1-$RUN" >/dev/null
[ "$(job_field state)" != done ] || { echo "FAIL: job $job was done before a worker was killed"; exit 1; }
"$BIN/tessera" watch "$job" >/dev/null 2>&1 || true
state=$("$BIN/tessera" status "$job" --json | python3 -c 'import json,sys; print(json.load(sys.stdin).get("state",""))')
[ "$state" = done ] || [ "$state" = DONE ] || [ "$state" = JOB_STATE_DONE ] \
  || { echo "FAIL: job $job ended in state '$state' after a worker was killed"; exit 1; }

echo "container test passed in $(( $(date +%s) - t0 ))s"
