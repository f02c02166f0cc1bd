#!/usr/bin/env bash
# The project's Python environment: creates .venv at the repo root (or $TESSERA_VENV) and
# installs the given pinned requirements files into it. Idempotent: a stamp per file records
# the hash of what was installed, so callers may run this every time.
# usage: scripts/venv.sh REQUIREMENTS.txt [...]; prints the venv's python on success.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="${TESSERA_VENV:-$root/.venv}"
if [[ ! -x "$venv/bin/python" ]]; then
  python3 -m venv "$venv" >&2 || { echo "venv: python3 -m venv failed (is python3-venv installed?)" >&2; exit 1; }
fi
for req in "$@"; do
  want="$(sha256sum "$req" | cut -d' ' -f1)"
  stamp="$venv/.stamp-$(echo "$req" | sha256sum | cut -c1-12)"
  [[ -f "$stamp" && "$(cat "$stamp")" == "$want" ]] && continue
  if ! "$venv/bin/python" -m pip install --disable-pip-version-check -q -r "$req" >&2; then
    echo "venv: pip could not install $req (no package index reachable?)" >&2
    exit 1
  fi
  echo "$want" > "$stamp"
done
echo "$venv/bin/python"
