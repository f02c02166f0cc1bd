#!/bin/sh
# ctest driver (label `reference`): path_mis against Mitsuba 3's path integrator on the
# project's Cornell box. Installs the pinned Mitsuba into the project venv first (the package
# index is reachable in CI); skipped (exit 77) with the reason only when that install fails.
ROOT="$1"; TESSERA="$2"; WORK="$3"
if ! PY=$("$ROOT/scripts/venv.sh" "$ROOT/tools/mitsuba/requirements.txt"); then
  echo "SKIP: could not install Mitsuba 3 into the project venv (see the pip message above)"
  exit 77
fi
exec "$PY" "$ROOT/bench/compare/reference.py" --tessera "$TESSERA" \
  --scene "$ROOT/scenes/cbox/cbox.xml" --work "$WORK"
