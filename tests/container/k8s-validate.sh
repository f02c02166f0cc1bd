#!/usr/bin/env bash
# Validates the Kubernetes manifests offline against the Kubernetes schemas: the base and
# every overlay as kustomize renders it. A deliberately broken manifest must be rejected, so
# that this test cannot pass with a validator that accepts anything.
# usage: k8s-validate.sh REPO_DIR
set -euo pipefail
REPO=$(cd "$1" && pwd)
K8S_VERSION=1.30.0
py=$("$REPO/scripts/venv.sh" "$REPO/tools/deploy/requirements.txt") \
  || { echo "FAIL: could not create the project venv for kubernetes-validate"; exit 1; }
validate() { "$(dirname "$py")/kubernetes-validate" --strict -k "$K8S_VERSION" "$@"; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

files=("$REPO"/deploy/k8s/base/coordinator.yaml "$REPO"/deploy/k8s/base/worker.yaml)
if command -v kubectl >/dev/null; then
  for overlay in "$REPO"/deploy/k8s/overlays/*/; do
    name=$(basename "$overlay")
    kubectl kustomize "$overlay" > "$work/$name.yaml" 2>"$work/$name.err" \
      || { cat "$work/$name.err"; echo "FAIL: kustomize could not render overlay $name"; exit 1; }
    files+=("$work/$name.yaml")
  done
else
  echo "note: kubectl is not installed, overlays are not rendered (base manifests only)"
fi
validate "${files[@]}"

# The negative control.
sed 's/replicas: 4/replicas: four/' "$REPO/deploy/k8s/base/worker.yaml" > "$work/broken.yaml"
if validate "$work/broken.yaml" >/dev/null 2>&1; then
  echo "FAIL: the validator accepted a manifest with replicas: four"; exit 1
fi
echo "manifests valid (Kubernetes $K8S_VERSION schemas): ${#files[@]} files"
