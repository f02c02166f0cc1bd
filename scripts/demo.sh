#!/usr/bin/env bash
# The main job on one machine: builds what it runs (scripts/setup.sh --mode demo: the build
# packages and the three programs, not the tests), starts a coordinator and two
# workers on loopback, submits Tessera's Cornell box, waits with a progress bar and writes
# out/cbox.exr and out/cbox.png. Everything it starts is stopped when it exits, however it
# exits. State and logs stay under out/ (out/state, out/logs).
# Extra arguments go to `tessera submit`, e.g. `scripts/demo.sh --spp 16`. It prints the
# dashboard's URL; TESSERA_DEMO_KEEP=1 keeps the farm up after the job until Ctrl-C.
set -euo pipefail
cd "$(dirname "$0")/.."

scripts/setup.sh --mode demo

BIN=build/bin
OUT=out
mkdir -p "$OUT/logs"
STATE="$OUT/state"
PORT_FILE="$OUT/state/port"
HTTP_PORT_FILE="$OUT/state/http-port"
rm -f "$PORT_FILE" "$HTTP_PORT_FILE"

PIDS=()
cleanup() {
  local rc=$?
  for pid in "${PIDS[@]}"; do kill -TERM "$pid" 2>/dev/null || true; done
  for pid in "${PIDS[@]}"; do
    for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    kill -KILL "$pid" 2>/dev/null || true
  done
  wait 2>/dev/null || true
  exit "$rc"
}
trap cleanup EXIT INT TERM

# Port 0: the coordinator takes any free port and writes it to a file.
"$BIN/tessera-coordinator" --listen 127.0.0.1:0 --state "$STATE" --port-file "$PORT_FILE" \
  --http-listen 127.0.0.1:0 --http-port-file "$HTTP_PORT_FILE" \
  >"$OUT/logs/coordinator.log" 2>&1 &
PIDS+=($!)
for _ in $(seq 100); do [ -s "$PORT_FILE" ] && break; sleep 0.1; done
[ -s "$PORT_FILE" ] || { echo "demo: the coordinator did not start (see $OUT/logs/coordinator.log)" >&2; exit 1; }
export TESSERA_COORDINATOR="127.0.0.1:$(cat "$PORT_FILE")"
echo "demo: coordinator on $TESSERA_COORDINATOR"
echo "demo: dashboard at http://127.0.0.1:$(cat "$HTTP_PORT_FILE")/ (open it while the job runs)"

THREADS=$(( $(nproc) / 2 ))
[ "$THREADS" -ge 1 ] || THREADS=1
for i in 1 2; do
  "$BIN/tessera-worker" --threads "$THREADS" --name "demo-worker-$i" \
    --cache "$OUT/state/worker-$i-cache" >"$OUT/logs/worker-$i.log" 2>&1 &
  PIDS+=($!)
done
echo "demo: 2 workers with $THREADS thread(s) each"

"$BIN/tessera" submit scenes/cbox/cbox.xml --wait -o "$OUT/cbox.exr" "$@"
"$BIN/tessera" workers
echo "demo: wrote $OUT/cbox.exr and $OUT/cbox.png"
# TESSERA_DEMO_KEEP=1: keep the farm (and its dashboard) up until Ctrl-C.
if [ -n "${TESSERA_DEMO_KEEP:-}" ]; then
  echo "demo: the dashboard stays at http://127.0.0.1:$(cat "$HTTP_PORT_FILE")/ until Ctrl-C"
  wait
fi
