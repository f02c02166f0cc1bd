#!/usr/bin/env bash
# clang-format (Debian's clang-format-14, else the packaged default) over the C++ sources of
# the given files and folders (default: the whole tree), with the repository's .clang-format.
#   tools/format.sh [PATH...]           rewrite the files in place
#   tools/format.sh --check [PATH...]   list the files that differ; exit 1 if any does
# Generated code and build folders are not ours to format. Exit 77: no clang-format here.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
# The sources: what git tracks, or every file when the tree is not a git checkout.
sources() { git ls-files -- "$@" 2>/dev/null || find "$@" -type f -not -path '*/build*/*'; }
check=0
if [ "${1:-}" = "--check" ]; then check=1; shift; fi
[ $# -gt 0 ] || set -- .
cf="$(command -v clang-format-14 || command -v clang-format || true)"
if [ -z "$cf" ]; then
  echo "SKIP: clang-format-14 is not installed (scripts/setup.sh installs it)"
  exit 77
fi
mapfile -t files < <(sources "$@" | grep -E '\.(cpp|h|hpp|cc)$' | grep -v '^fuzz/regressions/')
[ ${#files[@]} -gt 0 ] || { echo "format: no C++ files under $*"; exit 0; }
if [ "$check" = 0 ]; then
  "$cf" -i --style=file "${files[@]}"
  exit 0
fi
bad=()
for f in "${files[@]}"; do
  "$cf" --style=file --dry-run -Werror "$f" >/dev/null 2>&1 || bad+=("$f")
done
if [ ${#bad[@]} -gt 0 ]; then
  printf 'not clang-formatted: %s\n' "${bad[@]}"
  echo "format: ${#bad[@]} of ${#files[@]} files differ; run tools/format.sh ${*}"
  exit 1
fi
echo "format: ${#files[@]} files clean"
