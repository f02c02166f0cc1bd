#!/usr/bin/env bash
# Equal-spp error of the sobol sampler against the independent one on the project's Cornell
# boxes: relMSE at SPP samples per pixel against an independent reference of another seed
# (its own noise, from its halves, subtracted), averaged over seeds, for
#   independent | sobol (replicates of 32 samples, what the farm uses) | sobol replicate=0
#   (one randomisation for all samples: the most a scrambled sequence gives, no estimate)
#   | zsobol (replicates of 32, pixels decorrelated in Morton order).
#
# usage: bench/sampler/ratios.sh TESSERA OUT_DIR [RES] [SPP] [REF_SPP] [SEEDS]
#   defaults: RES 128, SPP 256, REF_SPP 8192, SEEDS "1 2 3"; CASES="FILE:INTEGRATOR ..."
#   picks the cases (default: both Cornell boxes with direct_mis and path_mis)
# Prints one table row per case and writes OUT_DIR/ratios.md. References are cached in
# OUT_DIR by name; delete them after a renderer change.
set -euo pipefail
tessera=$(realpath "$1")
out=$(realpath -m "$2")
res=${3:-128}
spp=${4:-256}
refspp=${5:-8192}
seeds=${6:-1 2 3}
here=$(cd "$(dirname "$0")/../.." && pwd)
threads=${THREADS:-2}

mkdir -p "$out"
# Scene variants beside the originals' meshes: the sampler element replaced.
rm -rf "$out/scenes"
cp -r "$here/scenes/cbox" "$out/scenes"
variant() {  # FILE NAME SAMPLER_XML -> path of the variant
    local src="$out/scenes/$1" dst="$out/scenes/${1%.xml}.$2.xml"
    python3 - "$src" "$dst" "$3" <<'EOF'
import re, sys
src, dst, sampler = sys.argv[1:4]
text = open(src).read()
new, n = re.subn(r"<sampler\b.*?</sampler>", sampler, text, count=1, flags=re.S)
if n != 1:
    sys.exit(f"{src}: no <sampler> element")
open(dst, "w").write(new)
EOF
    echo "$dst"
}
relmse() { "$tessera" diff "$1" "$2" --json | python3 -c 'import json,sys; print(json.load(sys.stdin)["relmse"])'; }

declare -A samplerXml=(
    [independent]='<sampler type="independent"><integer name="sampleCount" value="1"/></sampler>'
    [sobol]='<sampler type="sobol"><integer name="sampleCount" value="1"/></sampler>'
    [sobol0]='<sampler type="sobol"><integer name="sampleCount" value="1"/><integer name="replicate" value="0"/></sampler>'
    [zsobol]='<sampler type="zsobol"><integer name="sampleCount" value="1"/></sampler>'
)
variants=(independent sobol sobol0 zsobol)

table="$out/ratios.md"
{
    echo "| scene | integrator | relMSE independent | sobol | sobol replicate=0 | zsobol | ratio sobol/indep | ratio sobol0/indep | ratio zsobol/indep | reference self-relMSE |"
    echo "|---|---|---|---|---|---|---|---|---|---|"
} >"$table"
cases=${CASES:-cbox-diffuse.xml:direct_mis cbox-diffuse.xml:path_mis cbox.xml:direct_mis cbox.xml:path_mis}
for case in $cases; do
    file=${case%%:*}
    integ=${case#*:}
    base=${file%.xml}
    ref="$out/ref-$base-$integ-$res-$refspp.exr"
    if [[ ! -f $ref ]]; then
        "$tessera" render "$(variant "$file" independent "${samplerXml[independent]}")" \
            --integrator "$integ" --resolution "${res}x$res" --spp "$refspp" --pass-spp $((refspp / 8)) \
            --seed 1000003 --threads "$threads" --write-halves --no-log -o "$ref" >/dev/null
    fi
    self=$(python3 -c "print($(relmse "${ref%.exr}.half0.exr" "${ref%.exr}.half1.exr") / 4)")
    declare -A mean=()
    for v in "${variants[@]}"; do
        scene=$(variant "$file" "$v" "${samplerXml[$v]}")
        sum=0
        n=0
        for s in $seeds; do
            img="$out/$base-$integ-$v-$s.exr"
            "$tessera" render "$scene" --integrator "$integ" --resolution "${res}x$res" --spp "$spp" \
                --seed "$s" --threads "$threads" --no-log -o "$img" >/dev/null
            e=$(relmse "$img" "$ref")
            echo "$file $integ $v seed $s: relMSE $e" >&2
            sum=$(python3 -c "print($sum + $e - $self)")
            n=$((n + 1))
        done
        mean[$v]=$(python3 -c "print($sum / $n)")
    done
    row=$(python3 -c "
i, s, z, zs, r = ${mean[independent]}, ${mean[sobol]}, ${mean[sobol0]}, ${mean[zsobol]}, $self
print(f'| $file | $integ | {i:.4g} | {s:.4g} | {z:.4g} | {zs:.4g} | {s / i:.3f} | {z / i:.3f} | {zs / i:.3f} | {r:.3g} |')")
    echo "$row"
    echo "$row" >>"$table"
done
echo "written $table"
