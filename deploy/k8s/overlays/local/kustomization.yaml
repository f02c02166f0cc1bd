# A small local cluster (kind, minikube, k3s): two single-thread workers, a small volume.
# patchesJson6902 keeps this readable by old kustomize versions too (kubectl 1.20's).
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - ../../base
patchesJson6902:
  - target: {group: apps, version: v1, kind: Deployment, name: tessera-worker}
    path: worker-small.yaml
  - target: {version: v1, kind: PersistentVolumeClaim, name: tessera-coordinator-state}
    path: state-small.yaml
