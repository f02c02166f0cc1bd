#!/bin/sh
# ctest driver (label `reference`): path_mis against Mitsuba 3's path integrator on the
# project's Cornell box, in the project venv. Exit 77 (skipped) with a message when the venv
# or Mitsuba is missing: create it with tools/mitsuba/setup_venv.sh (needs network once).
ROOT="$1"; TESSERA="$2"; WORK="$3"
PY="$ROOT/.venv/bin/python"
if [ ! -x "$PY" ]; then
  echo "SKIP: no project venv at $ROOT/.venv (run tools/mitsuba/setup_venv.sh; it needs network access once)"
  exit 77
fi
exec "$PY" "$ROOT/tools/mitsuba/compare.py" --tessera "$TESSERA" \
  --scene "$ROOT/scenes/cbox/cbox.xml" --work "$WORK"
