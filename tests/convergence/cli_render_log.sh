#!/usr/bin/env bash
# `tessera render` writes a convergence log with the estimate and, against a reference with
# halves, the true error; `tessera report` reads it back; --target-error stops early.
# usage: cli_render_log.sh TESSERA SCENES_DIR WORK_DIR
set -euo pipefail
t="$1"; scene="$2/cbox/cbox-diffuse.xml"; w="$3"
rm -rf "$w"; mkdir -p "$w"
small=(--resolution 32x32 --threads 2 --integrator direct_mis)
"$t" render "$scene" "${small[@]}" --spp 256 --pass-spp 32 --seed 99 --write-halves -o "$w/ref.exr" >/dev/null
test -f "$w/ref.half0.exr" && test -f "$w/ref.half1.exr" && test -f "$w/ref.convergence.csv"
out="$("$t" render "$scene" "${small[@]}" --spp 8 --pass-spp 2 --reference "$w/ref.exr" -o "$w/a.exr")"
echo "$out"
grep -q "estimated relMSE [0-9]" <<<"$out"
grep -q "true relMSE [0-9]" <<<"$out"
# The image says its estimate and whether it can be trusted (iinfo: openimageio-tools, which
# scripts/setup.sh installs).
iinfo -v "$w/a.exr" | grep -q "tessera.estRelMSE: [0-9]"
iinfo -v "$w/a.exr" | grep -Eq "tessera.estReliable: [01]$"
log="$w/a.convergence.csv"
head -1 "$log" | grep -q "^# tessera convergence log v1"
grep -q "^# reference=ref.exr" "$log"
grep -q "^# reference_self_relmse=" "$log"
# 4 passes; the first has no estimate yet, the last has both errors.
[[ $(grep -c "^direct_mis,direct_mis," "$log") == 4 ]]
tail -1 "$log" | awk -F, '{ if ($3 != 3 || $6 != 8 || $9 == "" || $10 == "" || $11 == "") exit 1 }'
sed -n 's/^direct_mis,direct_mis,0,.*/&/p' "$log" | awk -F, '{ if ($9 != "") exit 1 }'
"$t" report "$log" -o "$w/report" --no-plot >/dev/null
test -s "$w/report/convergence.csv" && grep -q "| direct_mis |" "$w/report/summary.md"
# Target error: stops below the cap, with fewer samples than the cap's uniform render.
out="$("$t" render "$scene" "${small[@]}" --target-error 0.01 --max-spp 256 --pass-spp 1 --tile 16 -o "$w/t.exr" 2>/dev/null)"
echo "$out"
grep -q "target relMSE 0.01: reached" <<<"$out"
# Bad input is a clear error, not a crash.
if "$t" render "$scene" "${small[@]}" --max-spp 8 -o "$w/x.exr" 2>"$w/err"; then exit 1; fi
grep -q "max-spp goes with --target-error" "$w/err"
echo OK
