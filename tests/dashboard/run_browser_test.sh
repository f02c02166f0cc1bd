#!/bin/sh
# ctest driver for the browser test: needs Debian's chromium (scripts/setup.sh installs it)
# and websocket-client in the project venv. Either missing: skipped (77) with the reason.
ROOT="$1"; shift
CHROMIUM=$(command -v chromium || command -v chromium-browser)
if [ -z "$CHROMIUM" ]; then
  echo "SKIP: chromium is not installed (scripts/setup.sh installs Debian's chromium package)"
  exit 77
fi
if ! PY=$("$ROOT/scripts/venv.sh" "$ROOT/tests/dashboard/requirements.txt"); then
  echo "SKIP: could not install websocket-client into the project venv (see the pip message above)"
  exit 77
fi
exec "$PY" "$ROOT/tests/dashboard/browser_test.py" --chromium "$CHROMIUM" "$@"
