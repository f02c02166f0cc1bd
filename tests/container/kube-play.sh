#!/usr/bin/env bash
# Kubernetes smoke test (label `container`): the local overlay as kustomize renders it, run
# with `podman kube play` on the images of the container.images fixture. The coordinator and
# the workers come up, a job submitted from the host CLI equals a local render, the workers'
# and the coordinator's metrics answer on their annotated ports; then `podman kube down` and nothing is left.
#
# What podman kube play (4.3) does differently from Kubernetes, and how the test bridges it:
#  - no Services: the coordinator's pod joins the network with the Service's name as a DNS
#    alias, which is what the Service gives the workers on a cluster;
#  - every containerPort is published on the host (in Kubernetes only hostPort is): the
#    test's kustomization removes the ports, and the host talks to the pods' addresses;
#  - a Secret in the YAML is stored in a form its own secretKeyRef cannot read: the test
#    creates the podman secret `tessera-tokens` the way secretKeyRef reads it;
#  - HorizontalPodAutoscaler is ignored, the PVC becomes a plain named volume (size and
#    access mode ignored), gRPC probes are not run.
#
# usage: kube-play.sh REPO_DIR BUILD_BIN_DIR TAG
# exit 77 (ctest SKIP) where kubectl (for kustomize) is not installed: Debian 12 has none that
# reads this kustomization. Fails first, with the reason, where podman cannot run, the
# images are missing or names do not resolve on a podman network (common.sh).
set -euo pipefail
REPO=$(cd "$1" && pwd)
BIN=$(cd "$2" && pwd)
TAG=$3
HERE=$(cd "$(dirname "$0")" && pwd)
source "$HERE/common.sh"
if ! command -v kubectl >/dev/null; then
  echo "SKIP: kubectl is not installed: it renders the kustomize overlays (kubectl >= 1.21)"
  exit $SKIP
fi
podman kube --help >/dev/null 2>&1 || fail "this podman has no 'kube play' (podman >= 4 has)"
require_images
require_name_resolution

RUN="k$$"
NET="tessera-kube-$RUN"
WORK=$(mktemp -d)
played=()
cleanup() {
  set +e
  for f in "${played[@]}"; do podman kube down "$f" >/dev/null 2>&1; done
  podman volume rm -f tessera-coordinator-state >/dev/null 2>&1
  podman secret rm tessera-tokens >/dev/null 2>&1
  podman network rm -f "$NET" >/dev/null 2>&1
  rm -rf "$WORK" "$(dirname "$CONTAINERS_CONF")"
}
# The names come from the manifests, so a second farm of them cannot run on this machine.
if podman pod exists tessera-coordinator-pod-0 || podman volume exists tessera-coordinator-state \
   || podman secret inspect tessera-tokens >/dev/null 2>&1; then
  echo "FAIL: a tessera-coordinator pod, volume or tessera-tokens secret already exists (another run?)"
  exit 1
fi
trap cleanup EXIT
t0=$(date +%s)

# The overlay with this run's images and without container ports (see above).
mkdir -p "$WORK/k"
rel=$(python3 -c 'import os,sys; print(os.path.relpath(sys.argv[1], sys.argv[2]))' \
  "$REPO/deploy/k8s/overlays/local" "$WORK/k")
cat > "$WORK/k/kustomization.yaml" <<EOF
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources: [$rel]
images:
  - {name: tessera-coordinator, newName: localhost/tessera-coordinator, newTag: "$TAG"}
  - {name: tessera-worker, newName: localhost/tessera-worker, newTag: "$TAG"}
patches:
  - target: {kind: Deployment}
    patch: '[{"op": "remove", "path": "/spec/template/spec/containers/0/ports"}]'
EOF
kubectl kustomize "$WORK/k" > "$WORK/rendered.yaml" 2>"$WORK/kustomize.err" \
  || { cat "$WORK/kustomize.err"; echo "FAIL: kustomize could not render the local overlay"; exit 1; }
# One file per component (kustomize writes metadata, with its labels, before spec).
python3 - "$WORK" <<'PY'
import re, sys
work = sys.argv[1]
docs = open(work + "/rendered.yaml").read().split("\n---\n")
out = {"coordinator": [], "worker": []}
for d in docs:
    m = re.search(r"app.kubernetes.io/component: (\w+)", d)
    out[m.group(1)].append(d)
for k, v in out.items():
    open("%s/%s.yaml" % (work, k), "w").write("\n---\n".join(v) + "\n")
PY
replicas=$(awk '/kind: Deployment/{d=1} d && /replicas:/{print $2; exit}' "$WORK/worker.yaml")

python3 - > "$WORK/tokens.json" <<'PY'
import base64, json, os
print(json.dumps({k: base64.b64encode(os.environ[v].encode()).decode() for k, v in
                  (("client-token", "TESSERA_CLIENT_TOKEN"), ("worker-token", "TESSERA_WORKER_TOKEN"))}))
PY
podman secret create tessera-tokens "$WORK/tokens.json" >/dev/null
podman network create "$NET" >/dev/null

play() {
  played+=("$1")
  podman kube play "${@:2}" "$1" >"$WORK/play.log" 2>&1 \
    || { cat "$WORK/play.log"; echo "FAIL: podman kube play $(basename "$1")"; exit 1; }
}
play "$WORK/coordinator.yaml" --network "$NET:alias=tessera-coordinator"
play "$WORK/worker.yaml" --network "$NET"
echo "kube play in $(( $(date +%s) - t0 ))s"

ip_of() { podman inspect "$1" --format "{{(index .NetworkSettings.Networks \"$NET\").IPAddress}}"; }
coord_ip=$(ip_of tessera-coordinator-pod-0-coordinator)
[ -n "$coord_ip" ] || { echo "FAIL: the coordinator pod has no address on $NET"; exit 1; }
export TESSERA_COORDINATOR="$coord_ip:7411"
wait_workers "$replicas" || {
  pods=(tessera-coordinator-pod-0-coordinator)
  for ((i = 0; i < replicas; i++)); do pods+=("tessera-worker-pod-$i-worker"); done
  show_logs "${pods[@]}"; exit 1; }

SCENE="$REPO/scenes/cbox/cbox-diffuse.xml"
ARGS=(--spp 4 --seed 6 --integrator direct_mis)
"$BIN/tessera" render "$SCENE" "${ARGS[@]}" --threads 2 -o "$WORK/local.exr" >/dev/null
job=$("$BIN/tessera" submit "$SCENE" "${ARGS[@]}" --tile 32 --pass-spp 2 --wait -o "$WORK/farm.exr" | head -1)
"$BIN/tessera" diff "$WORK/farm.exr" "$WORK/local.exr" --max-relmse 1e-10 \
  || { echo "FAIL: the image rendered by the kube-played farm differs from the local render"; exit 1; }

# The workers' metrics on the port their pod template's annotations name.
mport=$(awk -F'"' '/prometheus.io\/port/{print $2; exit}' "$WORK/worker.yaml")
units_total=$("$BIN/tessera" status "$job" --json | python3 -c 'import json,sys; print(json.load(sys.stdin)["units_total"])')
sum=0
for ((i = 0; i < replicas; i++)); do
  wip=$(ip_of "tessera-worker-pod-$i-worker")
  n=$(scrape_metric "http://$wip:$mport/metrics" tessera_worker_units_done_total)
  [ "$n" != missing ] || { echo "FAIL: worker pod $i's /metrics has no units_done counter"; exit 1; }
  sum=$((sum + n))
done
[ "$sum" -eq "$units_total" ] \
  || { echo "FAIL: the worker pods' metrics count $sum units done, the job had $units_total"; exit 1; }
# The coordinator's own metrics (its HTTP listener, set by TESSERA_HTTP_LISTEN).
cport=$(awk -F'"' '/prometheus.io\/port/{print $2; exit}' "$WORK/coordinator.yaml")
merged=$(scrape_metric "http://$coord_ip:$cport/metrics" tessera_merges_total)
[ "$merged" != missing ] && [ "$merged" -ge "$units_total" ] \
  || { echo "FAIL: the coordinator's /metrics gives tessera_merges_total=$merged for a job of $units_total units"; exit 1; }

for f in "${played[@]}"; do
  podman kube down "$f" >"$WORK/down.log" 2>&1 || { cat "$WORK/down.log"; echo "FAIL: podman kube down"; exit 1; }
done
played=()
left=$(podman pod ps -q --filter name=tessera-)
[ -z "$left" ] || { echo "FAIL: pods left after kube down: $left"; exit 1; }
echo "kube play test passed in $(( $(date +%s) - t0 ))s ($replicas worker pods)"
