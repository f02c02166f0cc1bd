# Workers: stateless, scaled by replicas (or the autoscaler below). Each renders with as many
# threads as it is given CPUs; the grace period outlasts one work unit, so a scale-down lets a
# worker finish or return its lease.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: tessera-worker
  labels: {app.kubernetes.io/name: tessera, app.kubernetes.io/component: worker}
spec:
  replicas: 4
  selector:
    matchLabels: {app.kubernetes.io/name: tessera, app.kubernetes.io/component: worker}
  template:
    metadata:
      labels: {app.kubernetes.io/name: tessera, app.kubernetes.io/component: worker}
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "9464"
        prometheus.io/path: /metrics
    spec:
      securityContext: {runAsNonRoot: true, runAsUser: 10001}
      terminationGracePeriodSeconds: 120
      containers:
        - name: worker
          image: tessera-worker:latest
          imagePullPolicy: IfNotPresent
          args: ["--coordinator", "tessera-coordinator:7411", "--threads", "2",
                 "--cache", "/var/lib/tessera/cache"]
          env:
            - {name: TESSERA_METRICS_LISTEN, value: "0.0.0.0:9464"}
            - name: TESSERA_WORKER_TOKEN
              valueFrom: {secretKeyRef: {name: tessera-tokens, key: worker-token}}
          ports:
            - {name: metrics, containerPort: 9464}
          resources:
            requests: {cpu: "2", memory: 2Gi}
            limits: {cpu: "2", memory: 4Gi}
          volumeMounts:
            - {name: cache, mountPath: /var/lib/tessera/cache}
      volumes:
        - name: cache
          emptyDir: {sizeLimit: 8Gi}
---
# An example: scale workers on CPU use. A farm that wants to scale on queued units instead
# would feed the coordinator's metrics to an external-metrics adapter.
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: tessera-worker
  labels: {app.kubernetes.io/name: tessera, app.kubernetes.io/component: worker}
spec:
  scaleTargetRef: {apiVersion: apps/v1, kind: Deployment, name: tessera-worker}
  minReplicas: 1
  maxReplicas: 32
  metrics:
    - type: Resource
      resource:
        name: cpu
        target: {type: Utilization, averageUtilization: 70}
