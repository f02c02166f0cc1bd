#!/usr/bin/env bash
# `tessera diff` reads EXR itself and other formats (here the PNG previews) through the
# OpenImageIO module it loads on demand; without the module it says so, and EXR still works.
# usage: diff_formats.sh TESSERA SCENES_DIR WORK_DIR
set -euo pipefail
t="$1"; scene="$2/cbox/cbox-diffuse.xml"; w="$3"
rm -rf "$w"; mkdir -p "$w"
small=(--resolution 24x24 --threads 2 --integrator direct_mis --spp 4 --no-log)
"$t" render "$scene" "${small[@]}" --seed 1 -o "$w/a.exr" >/dev/null
"$t" render "$scene" "${small[@]}" --seed 2 -o "$w/b.exr" >/dev/null
test -f "$w/a.png" && test -f "$w/b.png"
json() { python3 -c 'import json,sys; d=json.load(sys.stdin); print(d[sys.argv[1]])' "$1"; }
# The same PNG: no difference. Two renders with different seeds: every format sees noise.
[[ $("$t" diff "$w/a.png" "$w/a.png" --json | json differing_pixels) == 0 ]]
[[ $("$t" diff "$w/a.png" "$w/b.png" --json | json differing_pixels) -gt 0 ]]
[[ $("$t" diff "$w/a.exr" "$w/b.exr" --json | json differing_pixels) -gt 0 ]]
# A client without the module beside it: PNG is a clear error, EXR is unaffected.
mkdir -p "$w/bare"
cp "$t" "$w/bare/tessera"
if "$w/bare/tessera" diff "$w/a.png" "$w/b.png" 2>"$w/err"; then echo "FAIL: PNG read without the module"; exit 1; fi
grep -q "libtessera-imageio.so is not installed" "$w/err" || { cat "$w/err"; exit 1; }
"$w/bare/tessera" diff "$w/a.exr" "$w/b.exr" >/dev/null
# The client itself does not link OpenImageIO (every command would load its libraries).
if ldd "$t" | grep -q libOpenImageIO; then echo "FAIL: the client links OpenImageIO"; exit 1; fi
echo "diff formats: ok"
