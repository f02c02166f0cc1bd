# One coordinator with a state volume and N workers on one machine (or one VM):
#   cp deploy/tessera.env.example deploy/tessera.env      # then put tokens in it
#   docker compose -f deploy/compose.yaml up -d --scale worker=4
#   TESSERA_WORKERS=4 podman-compose -f deploy/compose.yaml up -d
# (podman-compose 1.0 accepts --scale but ignores it: it starts deploy.replicas containers.)
# Images come from deploy/Dockerfile (docs/deploy.md). Site settings and the tokens live in
# the env file (default deploy/tessera.env, kept out of git; TESSERA_ENV_FILE points
# elsewhere); the ${...} below come from the shell or deploy/.env.
services:
  coordinator:
    image: ${TESSERA_COORDINATOR_IMAGE:-localhost/tessera-coordinator:latest}
    command: ["--listen", "0.0.0.0:7411", "--state", "/var/lib/tessera/state"]
    env_file: ["${TESSERA_ENV_FILE:-tessera.env}"]
    environment:
      # The dashboard and the coordinator's Prometheus /metrics.
      TESSERA_HTTP_LISTEN: "0.0.0.0:8080"
    ports:
      - "${TESSERA_BIND:-127.0.0.1}:${TESSERA_PORT:-7411}:7411"
      - "${TESSERA_BIND:-127.0.0.1}:${TESSERA_HTTP_PORT:-8080}:8080"
    volumes: ["tessera-state:/var/lib/tessera/state"]
    stop_grace_period: 30s
    restart: unless-stopped
  worker:
    image: ${TESSERA_WORKER_IMAGE:-localhost/tessera-worker:latest}
    command: ["--coordinator", "coordinator:7411", "--cache", "/var/lib/tessera/cache"]
    env_file: ["${TESSERA_ENV_FILE:-tessera.env}"]
    environment:
      TESSERA_METRICS_LISTEN: "0.0.0.0:9464"
    # Each replica's metrics on a free host port (`podman port` / `docker compose port`); a
    # Prometheus on the compose network scrapes worker:9464 instead.
    ports: ["${TESSERA_BIND:-127.0.0.1}::9464"]
    depends_on: [coordinator]
    deploy:
      replicas: ${TESSERA_WORKERS:-1}
    # Longer than one work unit, so that a stopping worker finishes or returns its lease.
    stop_grace_period: 120s
    restart: unless-stopped
volumes:
  tessera-state: {}
