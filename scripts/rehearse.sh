#!/usr/bin/env bash
# A rehearsal of a new user's first day: a fresh Debian 12 container (the project's
# minimal Debian base, tests/container/base-image.sh), a clean clone of HEAD in it (with
# ../shared mounted read-only where it exists), and one of the README's commands run there
# from nothing. A package or an assumption that setup misses fails here, not on a user's
# machine. Prints the wall time of each phase and keeps the full log.
#
#   scripts/rehearse.sh [demo|test] [CTEST ARG...]
#
#   test (default)  scripts/test.sh -LE container CTEST ARG... (podman inside podman is not
#                   rehearsed: run the container label on the host)
#   demo            scripts/demo.sh
#
# Only how this machine reaches its package sources is carried into the container: apt's
# sources and options, the CA certificates, pip's settings from the environment. Nothing
# installed here is. Needs podman and mmdebstrap (scripts/setup.sh installs both), as root.
# Environment: TESSERA_REHEARSAL_LOG (default: a file under /tmp, printed at the end).
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
WHAT=${1:-test}
[ $# -gt 0 ] && shift
case "$WHAT" in demo|test) ;; *) echo "rehearse: demo or test, not '$WHAT'" >&2; exit 2 ;; esac
command -v podman >/dev/null || { echo "rehearse: podman is not installed (scripts/setup.sh)" >&2; exit 1; }
say() { echo "rehearse: $*"; }
# The containers.conf the container tests use here (runc, ulimits this sandbox allows).
source "$ROOT/tests/container/podman-env.sh"

WORK=$(mktemp -d /tmp/tessera-rehearsal.XXXXXX)
NAME="tessera-rehearsal-$$"
LOG=${TESSERA_REHEARSAL_LOG:-$WORK.log}
cleanup() {
  podman rm -f -t 5 "$NAME" >/dev/null 2>&1 || true
  # The build tree was written by the container's root: remove it the same way.
  rm -rf "$WORK" "$(dirname "$CONTAINERS_CONF")"
}
trap cleanup EXIT
trap 'exit 130' INT TERM   # so that the EXIT trap removes the container and the clone

t0=$(date +%s)
BASE=$("$ROOT/tests/container/base-image.sh")
say "base image $BASE ($(( $(date +%s) - t0 )) s)"

# A clean clone of what is committed: no build tree, no .venv, no untracked files.
git clone -q --no-hardlinks "$ROOT" "$WORK/tessera"
git -C "$WORK/tessera" checkout -q "$(git -C "$ROOT" rev-parse HEAD)"
say "clone of $(git -C "$ROOT" rev-parse --short HEAD) (uncommitted changes are not in it)"

mounts=(-v "$WORK/tessera:/rehearsal/tessera")
shared=$(cd "$ROOT/.." && pwd)/shared
[ -d "$shared" ] && mounts+=(-v "$shared:/rehearsal/shared:ro")
# How this machine reaches its package sources.
mkdir -p "$WORK/apt/sources.list.d" "$WORK/apt/apt.conf.d"
[ -f /etc/apt/sources.list ] && cp /etc/apt/sources.list "$WORK/apt/"
cp /etc/apt/sources.list.d/*.sources /etc/apt/sources.list.d/*.list "$WORK/apt/sources.list.d/" 2>/dev/null || true
grep -l '^Acquire' /etc/apt/apt.conf.d/* 2>/dev/null | xargs -r cp -t "$WORK/apt/apt.conf.d/"
mounts+=(-v /etc/ssl/certs/ca-certificates.crt:/etc/tessera-host-ca.crt:ro)
envs=(-e PIP_CERT=/etc/tessera-host-ca.crt -e SSL_CERT_FILE=/etc/tessera-host-ca.crt
      -e REQUESTS_CA_BUNDLE=/etc/tessera-host-ca.crt -e CI=true)
while IFS='=' read -r k _; do
  [[ "$k" == PIP_* && "$k" != PIP_FIND_LINKS && "$k" != PIP_CERT ]] && envs+=(-e "$k")
done < <(env)

if [ "$WHAT" = demo ]; then
  cmd=(scripts/demo.sh)
else
  cmd=(scripts/test.sh -LE container "$@")
fi
# Inside: the apt configuration replaced by the host's, then the command, timed.
inner='set -e
rm -f /etc/apt/sources.list /etc/apt/sources.list.d/*
cp -r /rehearsal/apt/. /etc/apt/
cd /rehearsal/tessera
status=0
# CPU seconds beside the wall time: on a shared machine the wall time says little alone.
TIMEFORMAT="rehearse-inner: %R s wall, %U s user + %S s system CPU"
time { "$@" || status=$?; }
echo "rehearse-inner: exit $status"
exit $status'
say "running ${cmd[*]} in a fresh container (log: $LOG; load average: $(cut -d' ' -f1-3 /proc/loadavg))"
t1=$(date +%s)
rc=0
podman run --name "$NAME" --network host "${mounts[@]}" -v "$WORK/apt:/rehearsal/apt:ro" "${envs[@]}" \
  -w /rehearsal/tessera "$BASE" bash -c "$inner" rehearse "${cmd[@]}" >"$LOG" 2>&1 &
wait $! || rc=$?   # in the background, so that a signal reaches the traps at once
wall=$(( $(date +%s) - t1 ))

grep -E '^(setup|demo|rehearse-inner):' "$LOG" || true
awk '/Label Time Summary/,/^$/' "$LOG"
grep -E 'tests passed|Total Test time' "$LOG" || true
say "${cmd[*]}: exit $rc, ${wall} s wall in the container (load average now: $(cut -d' ' -f1-3 /proc/loadavg))"
exit $rc
