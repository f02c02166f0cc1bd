# The coordinator: a single replica holding the farm's state on one volume. `Recreate`, so
# that an update never runs two coordinators on the same state. It refuses to listen beyond
# loopback without tokens; they come from the Secret `tessera-tokens`, which is not part of
# these manifests (no token is ever committed). Create it once:
#   kubectl create secret generic tessera-tokens \
#     --from-literal=client-token=$(openssl rand -hex 32) \
#     --from-literal=worker-token=$(openssl rand -hex 32)
apiVersion: apps/v1
kind: Deployment
metadata:
  name: tessera-coordinator
  labels: {app.kubernetes.io/name: tessera, app.kubernetes.io/component: coordinator}
spec:
  replicas: 1
  strategy: {type: Recreate}
  selector:
    matchLabels: {app.kubernetes.io/name: tessera, app.kubernetes.io/component: coordinator}
  template:
    metadata:
      labels: {app.kubernetes.io/name: tessera, app.kubernetes.io/component: coordinator}
      # The dashboard's HTTP listener also serves the coordinator's Prometheus metrics.
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "8080"
        prometheus.io/path: /metrics
    spec:
      securityContext: {runAsNonRoot: true, runAsUser: 10001, fsGroup: 10001}
      terminationGracePeriodSeconds: 30
      containers:
        - name: coordinator
          image: tessera-coordinator:latest
          imagePullPolicy: IfNotPresent
          args: ["--listen", "0.0.0.0:7411", "--state", "/var/lib/tessera/state"]
          env:
            - {name: TESSERA_HTTP_LISTEN, value: "0.0.0.0:8080"}
            - name: TESSERA_CLIENT_TOKEN
              valueFrom: {secretKeyRef: {name: tessera-tokens, key: client-token}}
            - name: TESSERA_WORKER_TOKEN
              valueFrom: {secretKeyRef: {name: tessera-tokens, key: worker-token}}
          ports:
            - {name: grpc, containerPort: 7411}
            - {name: http, containerPort: 8080}
          readinessProbe:
            grpc: {port: 7411}
            periodSeconds: 5
          livenessProbe:
            grpc: {port: 7411}
            initialDelaySeconds: 10
            periodSeconds: 20
          resources:
            requests: {cpu: 500m, memory: 512Mi}
            limits: {cpu: "2", memory: 2Gi}
          volumeMounts:
            - {name: state, mountPath: /var/lib/tessera/state}
      volumes:
        - name: state
          persistentVolumeClaim: {claimName: tessera-coordinator-state}
---
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: tessera-coordinator-state
  labels: {app.kubernetes.io/name: tessera, app.kubernetes.io/component: coordinator}
spec:
  accessModes: [ReadWriteOnce]
  resources:
    requests: {storage: 10Gi}
---
apiVersion: v1
kind: Service
metadata:
  name: tessera-coordinator
  labels: {app.kubernetes.io/name: tessera, app.kubernetes.io/component: coordinator}
spec:
  selector: {app.kubernetes.io/name: tessera, app.kubernetes.io/component: coordinator}
  ports:
    - {name: grpc, port: 7411, targetPort: grpc}
    - {name: http, port: 8080, targetPort: http}
