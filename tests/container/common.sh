# Sourced by every container test script: podman present and usable (else exit 77, ctest's
# SKIP), a containers.conf that works in this sandbox, the image names of this ctest run, and
# the farm tokens. Expects REPO and TAG set by the caller.
SKIP=77
if ! command -v podman >/dev/null; then
  echo "SKIP: podman is not installed (scripts/setup.sh installs it)"; exit $SKIP
fi
source "$(dirname "${BASH_SOURCE[0]}")/podman-env.sh"
if ! podman info >/dev/null 2>&1; then
  echo "SKIP: podman cannot run here: $(podman info 2>&1 | tail -1)"; exit $SKIP
fi
WORKER_IMAGE="localhost/tessera-worker:$TAG"
COORD_IMAGE="localhost/tessera-coordinator:$TAG"

# Fails (not skips) when the images of this run are missing: they come from the
# container.images fixture, which ctest runs first even for `ctest -R container.compose`.
require_images() {
  for i in "$WORKER_IMAGE" "$COORD_IMAGE"; do
    podman image exists "$i" || { echo "FAIL: image $i is missing (built by the container.images test)"; exit 1; }
  done
}

# Tokens for the coordinator, the workers and the host CLI; a coordinator listening beyond
# loopback refuses to run without them.
new_token() { od -An -N32 -tx1 /dev/urandom | tr -d ' \n'; }
export TESSERA_CLIENT_TOKEN="${TESSERA_CLIENT_TOKEN:-$(new_token)}"
export TESSERA_WORKER_TOKEN="${TESSERA_WORKER_TOKEN:-$(new_token)}"

free_port() { python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])'; }

# Waits until `tessera workers --json` lists N workers (the farm is up), or fails.
wait_workers() {
  local n=$1 tries=${2:-200} got=0
  for _ in $(seq 1 "$tries"); do
    got=$("$BIN/tessera" workers --json 2>/dev/null | python3 -c 'import json,sys; print(len(json.load(sys.stdin)))' 2>/dev/null || echo 0)
    [ "$got" -ge "$n" ] && return 0
    sleep 0.2
  done
  echo "FAIL: $got of $n workers registered with the coordinator"; return 1
}

# Prints the value of an unlabelled sample NAME from the Prometheus text at URL, or "missing".
scrape_metric() {
  python3 - "$1" "$2" <<'PY'
import re, sys, urllib.request
try:
    text = urllib.request.urlopen(sys.argv[1], timeout=10).read().decode()
except Exception as e:
    print("missing"); sys.exit(0)
m = re.search(r"^%s (\S+)$" % re.escape(sys.argv[2]), text, re.M)
print(int(float(m.group(1))) if m else "missing")
PY
}
