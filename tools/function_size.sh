#!/bin/sh
# Functions a person can read: no function of the product code over 100 lines or of
# cyclomatic complexity over 30, as lizard measures them. Installs the pinned lizard into
# the project venv first; skipped (exit 77) with the reason only when that install fails.
# usage: tools/function_size.sh [PATHS...] (default: the product folders)
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
if ! PY=$("$ROOT/scripts/venv.sh" "$ROOT/tools/lint/requirements.txt"); then
  echo "SKIP: could not install lizard into the project venv (see the pip message above)"
  exit 77
fi
cd "$ROOT" || exit 1
[ $# -gt 0 ] || set -- render worker coordinator client common farm
out=$("$PY" -m lizard -C 30 -L 100 -w "$@") || {
  echo "$out"
  echo "FAIL: functions over 100 lines or complexity 30 (split them into named steps)"
  exit 1
}
echo "no function over 100 lines or complexity 30 in: $*"
