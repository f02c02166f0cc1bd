#!/usr/bin/env bash
# The convergence figures of docs/convergence.md: the project's diffuse Cornell box at 64x64,
# the direct_* and path_* integrators in passes of 2 spp up to 32 spp, each against a
# 4096-spp reference of its family (written with halves, so that its own noise is known),
# plus a target-error render; then `tessera report` into docs/convergence/.
# usage: tools/report/cbox_convergence.sh [BUILD_DIR] [WORK_DIR]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
build="${1:-$root/build}"
work="${2:-$root/out/convergence}"
t="$build/bin/tessera"
scene="$root/scenes/cbox/cbox-diffuse.xml"
common=(--resolution 64x64 --threads 2)
mkdir -p "$work"
"$t" render "$scene" "${common[@]}" --integrator direct_mis --spp 4096 --pass-spp 512 --seed 1000003 \
  --write-halves --no-log -o "$work/ref-direct.exr"
"$t" render "$scene" "${common[@]}" --integrator path_mis --spp 4096 --pass-spp 512 --seed 1000003 \
  --write-halves --no-log -o "$work/ref-path.exr"
logs=()
for i in direct_ems direct_mats direct_mis path_mats path_ems path_mis; do
  ref="$work/ref-direct.exr"; [[ $i == path_* ]] && ref="$work/ref-path.exr"
  "$t" render "$scene" "${common[@]}" --integrator "$i" --spp 32 --pass-spp 2 --seed 7 \
    --reference "$ref" -o "$work/$i.exr"
  logs+=("$work/$i.convergence.csv")
done
"$t" render "$scene" "${common[@]}" --integrator direct_mis --target-error 1e-3 --max-spp 64 \
  --pass-spp 1 --seed 7 --tile 16 --reference "$work/ref-direct.exr" \
  --label "direct_mis target 1e-3" -o "$work/direct_mis-target.exr"
logs+=("$work/direct_mis-target.convergence.csv")
"$t" report "${logs[@]}" -o "$root/docs/convergence"
