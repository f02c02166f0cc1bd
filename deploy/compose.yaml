# One coordinator with a state volume and N workers:
#   podman-compose -f deploy/compose.yaml up -d --scale worker=4     (or docker compose)
# Images come from deploy/Dockerfile (see README, "Running a farm"). Settings that differ
# per site go in deploy/tessera.env (copy tessera.env.example).
services:
  coordinator:
    image: ${TESSERA_COORDINATOR_IMAGE:-localhost/tessera-coordinator:latest}
    command: ["--listen", "0.0.0.0:7411", "--state", "/var/lib/tessera/state"]
    env_file: [tessera.env]
    ports: ["127.0.0.1:${TESSERA_PORT:-7411}:7411"]
    volumes: ["tessera-state:/var/lib/tessera/state"]
    stop_grace_period: 30s
  worker:
    image: ${TESSERA_WORKER_IMAGE:-localhost/tessera-worker:latest}
    command: ["--coordinator", "coordinator:7411", "--cache", "/var/lib/tessera/cache"]
    env_file: [tessera.env]
    depends_on: [coordinator]
    stop_grace_period: 120s
volumes:
  tessera-state: {}
