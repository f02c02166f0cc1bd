#!/usr/bin/env bash
# Compose test (label `container`): deploy/compose.yaml brought up with podman-compose, the
# images of the container.images fixture and two workers; a job submitted from the host CLI
# must equal a local render; both workers' metrics ports answer and together count the job's
# units, and the coordinator's /metrics (HTTP port) counts its merges; the job, its result
# and the blobs survive a coordinator restart (its state volume); after `down` nothing the
# test created is left (containers, volume, network).
#
# usage: compose.sh REPO_DIR BUILD_BIN_DIR TAG
# Fails first, with the reason, where podman or podman-compose cannot run, the images are
# missing or names do not resolve on a podman network (common.sh).
set -euo pipefail
REPO=$(cd "$1" && pwd)
BIN=$(cd "$2" && pwd)
TAG=$3
HERE=$(cd "$(dirname "$0")" && pwd)
source "$HERE/common.sh"
command -v podman-compose >/dev/null || fail "podman-compose is not installed (scripts/setup.sh installs it)"
require_images
require_name_resolution

PROJ="tessera-compose-$$"
WORK=$(mktemp -d)
# A copy, so that a deploy/.env of the developer's (which podman-compose reads and lets
# override the environment) cannot change what is tested.
cp "$REPO/deploy/compose.yaml" "$WORK/compose.yaml"
compose() { podman-compose -p "$PROJ" -f "$WORK/compose.yaml" "$@"; }
leftovers() {
  podman ps -a -q --filter "label=io.podman.compose.project=$PROJ"
  podman volume ls -q --filter "label=io.podman.compose.project=$PROJ"
  podman network ls -q --filter "label=io.podman.compose.project=$PROJ"
}
cleanup() {
  set +e
  compose down -v >/dev/null 2>&1
  podman ps -a -q --filter "label=io.podman.compose.project=$PROJ" | xargs -r podman rm -f >/dev/null 2>&1
  podman volume ls -q --filter "label=io.podman.compose.project=$PROJ" | xargs -r podman volume rm -f >/dev/null 2>&1
  podman network ls -q --filter "label=io.podman.compose.project=$PROJ" | xargs -r podman network rm -f >/dev/null 2>&1
  rm -rf "$WORK" "$(dirname "$CONTAINERS_CONF")"
}
trap cleanup EXIT
t0=$(date +%s)

# The env file a site would write from deploy/tessera.env.example.
cat > "$WORK/tessera.env" <<ENV
TESSERA_CLIENT_TOKEN=$TESSERA_CLIENT_TOKEN
TESSERA_WORKER_TOKEN=$TESSERA_WORKER_TOKEN
TESSERA_THREADS=1
TESSERA_LOG_LEVEL=info
ENV
port=$(free_port)
export TESSERA_ENV_FILE="$WORK/tessera.env" TESSERA_PORT=$port TESSERA_HTTP_PORT=$(free_port) \
  TESSERA_WORKERS=2 TESSERA_COORDINATOR_IMAGE="$COORD_IMAGE" TESSERA_WORKER_IMAGE="$WORKER_IMAGE"
# --scale for compose implementations that honour it; podman-compose 1.0 reads deploy.replicas.
compose up -d --scale worker=2 >"$WORK/up.log" 2>&1 \
  || { cat "$WORK/up.log"; echo "FAIL: podman-compose up"; exit 1; }
echo "compose up in $(( $(date +%s) - t0 ))s"

workers=$(podman ps -q --filter "label=io.podman.compose.project=$PROJ" \
  --filter "label=com.docker.compose.service=worker" | wc -l)
[ "$workers" -eq 2 ] || { cat "$WORK/up.log"; echo "FAIL: $workers worker containers running, not 2"; exit 1; }

export TESSERA_COORDINATOR="127.0.0.1:$port"
coord="${PROJ}_coordinator_1"
wait_workers 2 || { show_logs "$coord" "${PROJ}_worker_1" "${PROJ}_worker_2"; exit 1; }

SCENE="$REPO/scenes/cbox/cbox-diffuse.xml"
ARGS=(--spp 4 --seed 5 --integrator direct_mis)
"$BIN/tessera" render "$SCENE" "${ARGS[@]}" --threads 2 -o "$WORK/local.exr" >/dev/null
job=$("$BIN/tessera" submit "$SCENE" "${ARGS[@]}" --tile 32 --pass-spp 2 --wait -o "$WORK/farm.exr" | head -1)
"$BIN/tessera" diff "$WORK/farm.exr" "$WORK/local.exr" --max-relmse 1e-10 \
  || { echo "FAIL: the compose farm's image differs from the local render"; exit 1; }

# Each worker's metrics port, published by compose on a free host port.
units_total=$("$BIN/tessera" status "$job" --json | python3 -c 'import json,sys; print(json.load(sys.stdin)["units_total"])')
sum=0
for i in 1 2; do
  hp=$(podman port "${PROJ}_worker_$i" 9464/tcp | head -1)
  [ -n "$hp" ] || { echo "FAIL: worker $i publishes no metrics port"; exit 1; }
  n=$(scrape_metric "http://$hp/metrics" tessera_worker_units_done_total)
  [ "$n" != missing ] || { echo "FAIL: worker $i's /metrics has no units_done counter"; exit 1; }
  sum=$((sum + n))
done
[ "$sum" -eq "$units_total" ] \
  || { echo "FAIL: the workers' metrics count $sum units done, the job had $units_total"; exit 1; }
# The coordinator's own metrics (its HTTP listener, set by TESSERA_HTTP_LISTEN).
merged=$(scrape_metric "http://127.0.0.1:$TESSERA_HTTP_PORT/metrics" tessera_merges_total)
[ "$merged" != missing ] && [ "$merged" -ge "$units_total" ] \
  || { echo "FAIL: the coordinator's /metrics gives tessera_merges_total=$merged for a job of $units_total units"; exit 1; }

# The state volume outlives the coordinator's process: after a restart the job is still
# known and done (its database), its result is on the volume, and so are the scene's blobs,
# so that submitting the scene again uploads nothing.
vol=$(podman volume ls -q --filter "label=io.podman.compose.project=$PROJ")
[ "$(echo "$vol" | wc -w)" -eq 1 ] || { echo "FAIL: expected one project volume, found: $vol"; exit 1; }
podman restart -t 10 "$coord" >/dev/null
[ -f "$(podman volume inspect --format '{{.Mountpoint}}' "$vol")/results/$job.exr" ] \
  || { echo "FAIL: job $job's result is not on the state volume after a restart"; exit 1; }
state=""
for _ in $(seq 1 100); do
  state=$("$BIN/tessera" status "$job" --json 2>/dev/null | python3 -c 'import json,sys; print(json.load(sys.stdin)["state"])' 2>/dev/null) && break
  sleep 0.2
done
[ "$state" = done ] || { echo "FAIL: after a coordinator restart job $job is '$state', not done"; exit 1; }
again=$("$BIN/tessera" submit "$SCENE" "${ARGS[@]}" 2>&1)
echo "$again" | grep -q "uploaded 0 of" \
  || { echo "$again"; echo "FAIL: after a restart the coordinator had lost the scene's blobs"; exit 1; }

compose down -v >"$WORK/down.log" 2>&1 || { cat "$WORK/down.log"; echo "FAIL: podman-compose down"; exit 1; }
# podman-compose 1.0 leaves the project's network behind: remove it as a user would.
podman network ls -q --filter "label=io.podman.compose.project=$PROJ" | xargs -r podman network rm >/dev/null
left=$(leftovers)
[ -z "$left" ] || { echo "FAIL: left behind after down: $left"; exit 1; }
echo "compose test passed in $(( $(date +%s) - t0 ))s"
