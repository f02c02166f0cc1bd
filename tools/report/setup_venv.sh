#!/usr/bin/env bash
# Creates the project's Python environment (.venv at the repo root) for tools/report/plot.py.
# Idempotent: does nothing when .venv already holds exactly these requirements (a stamp file
# records the hash of requirements.txt), so `tessera report` can call it on every run.
# Exit status: 0 when the venv is ready, non-zero (with the reason on stderr) otherwise.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/../.." && pwd)"
venv="${TESSERA_VENV:-$root/.venv}"
req="$here/requirements.txt"
stamp="$venv/.tessera-report-requirements"
want="$(sha256sum "$req" | cut -d' ' -f1)"
if [[ -x "$venv/bin/python" && -f "$stamp" && "$(cat "$stamp")" == "$want" ]]; then
  exit 0
fi
if [[ ! -x "$venv/bin/python" ]]; then
  python3 -m venv "$venv" || { echo "setup_venv: python3 -m venv failed (is python3-venv installed?)" >&2; exit 1; }
fi
if ! "$venv/bin/python" -m pip install --disable-pip-version-check -q -r "$req" >&2; then
  echo "setup_venv: pip could not install $req (no network or no package index reachable?)" >&2
  exit 1
fi
echo "$want" > "$stamp"
