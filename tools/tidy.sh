#!/usr/bin/env bash
# clang-tidy (Debian's clang-tidy-14) with the repository's .clang-tidy over the C++ sources
# of the given files and folders (default: the whole tree) that the build compiles, using
# BUILD/compile_commands.json (cmake --preset release writes it).
#   tools/tidy.sh [-p BUILD] [PATH...]     exit 1 on any finding, 77 without clang-tidy
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
# The sources: what git tracks, or every file when the tree is not a git checkout.
sources() { git ls-files -- "$@" 2>/dev/null || find "$@" -type f -not -path '*/build*/*'; }
build=build
if [ "${1:-}" = "-p" ]; then build="$2"; shift 2; fi
[ $# -gt 0 ] || set -- .
ct="$(command -v clang-tidy-14 || command -v clang-tidy || true)"
if [ -z "$ct" ]; then
  echo "SKIP: clang-tidy-14 is not installed (scripts/setup.sh installs it)"
  exit 77
fi
db="$build/compile_commands.json"
[ -f "$db" ] || { echo "tidy: $db is missing (configure with cmake --preset release)"; exit 1; }
# A unity build's database names the batch files, not the sources: give each source the
# command of its batch, in a database of our own.
if grep -q '/Unity/unity_' "$db"; then
  tmp="$(mktemp -d)"
  trap 'rm -rf "$tmp"' EXIT
  python3 - "$db" "$tmp/compile_commands.json" <<'PY'
import json, re, sys
out = []
for e in json.load(open(sys.argv[1])):
    m = re.search(r"/Unity/unity_\d+_cxx\.cxx$", e["file"])
    if not m:
        out.append(e)
        continue
    for src in re.findall(r'^#include "(.+)"$', open(e["file"]).read(), re.M):
        out.append(dict(e, file=src, command=e["command"].replace(e["file"], src)))
json.dump(out, open(sys.argv[2], "w"), indent=1)
PY
  db="$tmp/compile_commands.json"
  build="$tmp"
fi
mapfile -t files < <(sources "$@" | grep -E '\.cpp$' | while read -r f; do
  grep -q "\"file\": \"\(.*/\)\?$f\"" "$db" && echo "$f"; done)
# Nothing to check is an error: a gate over folders that compiles none of them checks nothing.
[ ${#files[@]} -gt 0 ] || { echo "tidy: no compiled C++ files under $*"; exit 1; }
failed=0
for f in "${files[@]}"; do
  if ! out="$("$ct" -p "$build" --quiet "$f" 2>&1)"; then
    echo "$out" | grep -v "warnings generated\|^Suppressed\|^Use -header-filter\|NOLINT" || true
    failed=$((failed + 1))
  fi
done
if [ "$failed" -gt 0 ]; then
  echo "tidy: findings in $failed of ${#files[@]} files"
  exit 1
fi
echo "tidy: ${#files[@]} files clean"
