#!/usr/bin/env bash
# Equal-spp error of the film's two ways of using the reconstruction filter, on the project's
# Cornell boxes with their filter (Nori's Gaussian, radius 2, stddev 0.5): splatting (uniform
# positions in the pixel, each sample weighted into every pixel the filter reaches; the
# default) against filter importance sampling (<boolean name="importance" value="true"/>:
# positions drawn from the filter, each sample in its own pixel). relMSE at SPP samples per
# pixel against a splatted reference of another seed, averaged over seeds, for the independent
# and sobol samplers, and the ratio importance / splatting (above 1: importance is worse).
#
# usage: bench/sampler/film.sh TESSERA OUT_DIR [RES] [SPP] [REF_SPP] [SEEDS]
#   defaults: RES 128, SPP 16, REF_SPP 2048, SEEDS "1 2 3 4"; CASES="FILE:INTEGRATOR ..."
#   (default: cbox-diffuse.xml with direct_mis, cbox.xml with path_mis)
# Prints one row per case and sampler and writes OUT_DIR/film.md. References are cached in
# OUT_DIR by name; delete them after a renderer change.
set -euo pipefail
tessera=$(realpath "$1")
out=$(realpath -m "$2")
res=${3:-128}
spp=${4:-16}
refspp=${5:-2048}
seeds=${6:-1 2 3 4}
here=$(cd "$(dirname "$0")/../.." && pwd)
threads=${THREADS:-2}

mkdir -p "$out"
rm -rf "$out/scenes"
cp -r "$here/scenes/cbox" "$out/scenes"
importance() {  # FILE -> the variant with the camera's filter importance sampled
    local src="$out/scenes/$1" dst="$out/scenes/${1%.xml}.importance.xml"
    python3 - "$src" "$dst" <<'PY'
import sys
src, dst = sys.argv[1:3]
text = open(src).read()
if "<rfilter" in text:
    sys.exit(f"{src}: has its own rfilter; this bench adds the default Gaussian's")
cam = '<camera type="perspective">'
if cam not in text:
    sys.exit(f"{src}: no {cam}")
rf = '<rfilter type="gaussian"><boolean name="importance" value="true"/></rfilter>'
open(dst, "w").write(text.replace(cam, cam + rf, 1))
PY
    echo "$dst"
}
relmse() { "$tessera" diff "$1" "$2" --json | python3 -c 'import json,sys; print(json.load(sys.stdin)["relmse"])'; }
mean() { python3 -c 'import sys; v=[float(x) for x in sys.argv[1:]]; print(sum(v)/len(v))' "$@"; }

table="$out/film.md"
{
    echo "| scene | integrator | sampler | relMSE splatting | relMSE importance | importance / splatting |"
    echo "|---|---|---|---|---|---|"
} >"$table"
cases=${CASES:-cbox-diffuse.xml:direct_mis cbox.xml:path_mis}
for case in $cases; do
    file=${case%%:*}
    integ=${case#*:}
    base=${file%.xml}
    splat="$out/scenes/$file"
    fis=$(importance "$file")
    ref="$out/ref.$base.$integ.$res.$refspp.exr"
    if [ ! -f "$ref" ]; then
        "$tessera" render "$splat" --integrator "$integ" --resolution "${res}x${res}" \
            --spp "$refspp" --sampler sobol --seed 1000003 --threads "$threads" --no-log \
            -o "$ref" >/dev/null
    fi
    for sampler in independent sobol; do
        a=() b=()
        for seed in $seeds; do
            for kind in splat fis; do
                scene=$splat
                [ "$kind" = fis ] && scene=$fis
                img="$out/$base.$integ.$sampler.$kind.$seed.exr"
                "$tessera" render "$scene" --integrator "$integ" --resolution "${res}x${res}" \
                    --spp "$spp" --sampler "$sampler" --seed "$seed" --threads "$threads" \
                    --no-log -o "$img" >/dev/null
                if [ "$kind" = splat ]; then a+=("$(relmse "$img" "$ref")"); else b+=("$(relmse "$img" "$ref")"); fi
            done
        done
        ma=$(mean "${a[@]}") mb=$(mean "${b[@]}")
        ratio=$(python3 -c "print(f'{$mb / $ma:.2f}')")
        row="| $file | $integ | $sampler | $(printf %.3g "$ma") | $(printf %.3g "$mb") | $ratio |"
        echo "$row" | tee -a "$table"
    done
done
