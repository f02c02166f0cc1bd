#!/usr/bin/env bash
# The project venv with the plotting requirements of `tessera report` (see scripts/venv.sh).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
"$here/../../scripts/venv.sh" "$here/requirements.txt" >/dev/null
