#!/usr/bin/env python3
"""path_guided against path_mis: efficiency 1 / (relMSE x CPU seconds), training included, at
the same image spp, by scene, as a markdown table.

For every scene a path_mis reference is rendered once (cached in OUT/refs, keyed by the
scene's content, resolution and spp, with its halves so that its own noise is known and taken
off every error). Then each integrator renders the scene with each seed; CPU seconds and the
true relMSE come from the final record of the render's convergence log (CPU time counts from
before training). The table gives, per scene, the medians over seeds of both integrators'
relMSE, CPU seconds and efficiency, and the median of the per-seed efficiency ratios.

    bench/guiding/efficiency.py --bin build/bin/tessera --out /tmp/guiding > table.md

path_guided runs with its defaults; with --min-gain it renders a copy of each scene that names
path_guided with that minGain (0: the guide is kept whatever it gains).

Python 3, stdlib only. Progress goes to stderr, the table to stdout (and OUT/table.md).
"""
import argparse
import importlib.util
import os
import statistics
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))
_spec = importlib.util.spec_from_file_location("estimate_table", os.path.join(HERE, "..", "convergence", "estimate_table.py"))
et = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(et)
sys.path.insert(0, HERE)
from guided_scene import guided_scene  # noqa: E402

DEFAULT_SCENES = [
    "scenes/cbox/cbox.xml",
    "scenes/validation/glass-ball.xml",
    "scenes/validation/tiny-light-glass.xml",
    "scenes/cbox/cbox-diffuse.xml",
]


def render(args, scene, ref, integrator, seed):
    """(true relMSE without the reference's noise, CPU seconds) of one render."""
    stem = os.path.splitext(os.path.basename(scene))[0]
    override = ("--integrator", integrator)
    if integrator == "path_guided" and args.min_gain is not None:
        scene = guided_scene(scene, os.path.join(args.out, "guided-" + stem), args.min_gain)
        override = ()
    run_dir = os.path.join(args.out, "runs")
    os.makedirs(run_dir, exist_ok=True)
    out = os.path.join(run_dir, f"{stem}-{integrator}-seed{seed}.exr")
    csv_path = out[: -len(".exr")] + ".csv"
    et.run([args.bin, "render", scene, "--resolution", f"{args.res}x{args.res}", "--spp", str(args.spp),
            "--seed", str(seed), *override, "--threads", str(args.threads),
            "--reference", ref, "--log", csv_path, "-o", out])
    meta, rows = et.read_log(csv_path)
    self_noise = float(meta.get("reference_self_relmse") or 0.0)
    last = rows[-1]
    return float(last["relmse"]) - self_noise, float(last["cpu_seconds"])


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bin", default=os.path.join(ROOT, "build", "bin", "tessera"))
    ap.add_argument("--out", default="/tmp/tessera-guiding")
    ap.add_argument("--scenes", nargs="*", default=[os.path.join(ROOT, s) for s in DEFAULT_SCENES])
    ap.add_argument("--res", type=int, default=128)
    ap.add_argument("--spp", type=int, default=256)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--ref-spp", type=int, default=8192)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--min-gain", type=float, default=None)
    args = ap.parse_args()
    args.ref_sampler = "independent"

    lines = [f"| scene | path_mis relMSE | path_guided relMSE | path_mis CPU s | path_guided CPU s "
             f"| efficiency ratio, median (min–max) |", "|---|---|---|---|---|---|"]
    for scene in args.scenes:
        stem = os.path.splitext(os.path.basename(scene))[0]
        ref = et.reference(args, scene, "path_mis")
        res = {"path_mis": [], "path_guided": []}
        for s in range(args.seeds):
            for integ in res:
                res[integ].append(render(args, scene, ref, integ, 11 + s))
            et.log(f"{stem}: seed {s} done")
        ratios = [(m[0] * m[1]) / (g[0] * g[1]) for m, g in zip(res["path_mis"], res["path_guided"])]
        med = lambda xs: statistics.median(xs)
        lines.append(
            f"| {stem} | {med([r[0] for r in res['path_mis']]):.4g} | {med([r[0] for r in res['path_guided']]):.4g} "
            f"| {med([r[1] for r in res['path_mis']]):.2f} | {med([r[1] for r in res['path_guided']]):.2f} "
            f"| {med(ratios):.2f} ({min(ratios):.2f}–{max(ratios):.2f}) |")
    table = "\n".join(lines) + "\n"
    gain = "" if args.min_gain is None else f", path_guided with minGain {args.min_gain:g}"
    note = (f"\n{args.res}x{args.res}, {args.spp} spp, {args.seeds} seeds, {args.threads} threads{gain}; "
            f"references path_mis at {args.ref_spp} spp (their own noise taken off).\n")
    with open(os.path.join(args.out, "table.md"), "w") as f:
        f.write(table + note)
    sys.stdout.write(table + note)


if __name__ == "__main__":
    main()
