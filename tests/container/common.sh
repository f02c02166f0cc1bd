# Sourced by every container test script: its preconditions, each failing with what is
# wrong and what fixes it (podman installed and able to run, a containers.conf that works in
# this sandbox, the images of this ctest run, names resolving on a podman network), the
# image names, the farm tokens and log tails for a farm that did not come up. Expects REPO
# and TAG set by the caller.
SKIP=77
fail() { echo "FAIL: $*"; exit 1; }
command -v podman >/dev/null || fail "podman is not installed (scripts/setup.sh installs it)"
source "$(dirname "${BASH_SOURCE[0]}")/podman-env.sh"
_podman_err=$(podman info 2>&1 >/dev/null) \
  || fail "podman cannot run here: $(echo "$_podman_err" | tail -1)"
WORKER_IMAGE="localhost/tessera-worker:$TAG"
COORD_IMAGE="localhost/tessera-coordinator:$TAG"

# The images come from the container.images fixture, which ctest runs first even for
# `ctest -R container.compose`.
require_images() {
  for i in "$WORKER_IMAGE" "$COORD_IMAGE"; do
    podman image exists "$i" || fail "image $i is missing (built by the container.images test)"
  done
}

# Containers on a podman network must find each other by name (the workers reach the
# coordinator as "coordinator" or "tessera-coordinator"). Checked with two throw-away
# containers of the worker image on a network of their own: one with an alias, the other
# resolving it.
require_name_resolution() {
  local backend net="tessera-dnsprobe-$$" srv="dnsprobe-$$" out="" ok=0
  backend=$(podman info --format '{{.Host.NetworkBackend}}')
  if [ "$backend" = cni ] && [ ! -x /usr/lib/cni/dnsname ]; then
    fail "podman's network backend is CNI without the dnsname plugin, so containers cannot" \
      "resolve each other's names (workers log 'DNS resolution failed'). scripts/setup.sh" \
      "installs netavark and aardvark-dns and switches podman to them; run" \
      "scripts/podman-network.sh as root to see why it did not switch."
  fi
  podman network create "$net" >/dev/null || fail "podman network create $net failed"
  if podman run -d --name "$srv" --network "$net" --network-alias tessera-dns-probe \
       --entrypoint sleep "$WORKER_IMAGE" 60 >/dev/null 2>&1; then
    for _ in 1 2 3; do
      out=$(podman run --rm --network "$net" --entrypoint getent "$WORKER_IMAGE" hosts tessera-dns-probe 2>&1) \
        && { ok=1; break; }
      sleep 0.5
    done
  else
    out="the probe container did not start"
  fi
  podman rm -f -t 0 "$srv" >/dev/null 2>&1 || true
  podman network rm -f "$net" >/dev/null 2>&1 || true
  [ "$ok" = 1 ] || fail "a container on a podman network ($backend backend) cannot resolve another's" \
    "name: ${out:-no answer}"
}

# The last lines of each container's log, for a farm that did not come up.
show_logs() {
  for c in "$@"; do
    echo "--- last 20 lines of the log of $c ---"
    podman logs "$c" 2>&1 | tail -20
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
    got=$("$BIN/tessera" workers --json 2>/dev/null | python3 -c 'import json,sys; print(len(json.load(sys.stdin)["workers"]))' 2>/dev/null || echo 0)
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
