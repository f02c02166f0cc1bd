#!/usr/bin/env bash
# Creates the project venv (.venv at the repository root) with the pinned Mitsuba 3 used by
# the `reference` tests. Needs network access to the Python package index once; idempotent.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/../.." && pwd)"
if [ ! -x "$ROOT/.venv/bin/python" ]; then
  python3 -m venv "$ROOT/.venv"
fi
"$ROOT/.venv/bin/pip" install -q -r "$ROOT/tools/mitsuba/requirements.txt"
"$ROOT/.venv/bin/python" -c "import mitsuba as mi; mi.set_variant('scalar_rgb'); print('mitsuba', mi.__version__)"
