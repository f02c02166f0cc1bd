#!/usr/bin/env python3
"""The live error estimate against the truth: estimate / true relMSE by scene, passes and seed,
with the estimate's reliability flag, as a markdown table.

For every scene, a reference is rendered once (cached in OUT/refs, keyed by the scene's
content, resolution, spp and sampler) with --write-halves, so that its own noise is known:
`tessera render --reference` writes it into the log as `# reference_self_relmse=`, and it is
subtracted from every true relMSE. Then, per seed, the scene is rendered in passes of
--pass-spp samples against that reference, and the convergence log is read after 1, 2, 4, ...
passes: est_relmse / (relmse - self), flagged when est_reliable is 0.

    bench/convergence/estimate_table.py --bin build/bin/tessera --out /tmp/estimate_table \\
        --sampler independent > table.md

Python 3, stdlib only. Progress goes to stderr, the table to stdout (and OUT/table-SAMPLER.md).
Delete OUT/refs after a change of the renderer (not needed after one of the estimator).
"""
import argparse
import csv
import hashlib
import os
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))
DEFAULT_SCENES = [
    "scenes/cbox/cbox.xml",
    "scenes/cbox/cbox-diffuse.xml",
    "scenes/validation/small-light.xml",
    "scenes/validation/glass-ball.xml",
    "scenes/validation/dark-room-window.xml",
    "scenes/validation/tiny-light-glass.xml",
]
ANY_PASS = (0.5, 2.0)
FROM_8 = (0.75, 1.33)


def log(msg):
    print(msg, file=sys.stderr, flush=True)


def run(cmd):
    t0 = time.time()
    p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if p.returncode != 0:
        sys.exit(f"failed ({p.returncode}): {' '.join(cmd)}\n{p.stdout}{p.stderr}")
    # The table states the reference's noise against the errors; tessera's warning about it is left out.
    err = [l for l in p.stderr.splitlines()
           if l.strip() and "reference's own noise" not in l and not l.startswith("training: ")]
    if err:
        log("  " + "\n  ".join(err))
    return time.time() - t0


def scene_digest(path):
    """Hash of the scene file and the meshes beside it, so an edited scene gets a new reference."""
    h = hashlib.sha256(open(path, "rb").read())
    meshes = os.path.join(os.path.dirname(path), "meshes")
    if os.path.isdir(meshes):
        for name in sorted(os.listdir(meshes)):
            h.update(name.encode() + open(os.path.join(meshes, name), "rb").read())
    return h.hexdigest()[:10]


def reference(args, scene, integrator=None):
    """The cached reference of a scene (with the scene's integrator, or `integrator`)."""
    stem = os.path.splitext(os.path.basename(scene))[0]
    which = f"-{integrator}" if integrator else ""
    ref = os.path.join(args.out, "refs", f"{stem}-{scene_digest(scene)}-{args.res}-{args.ref_spp}-{args.ref_sampler}{which}.exr")
    if os.path.exists(ref):
        return ref
    os.makedirs(os.path.dirname(ref), exist_ok=True)
    log(f"{stem}: reference, {args.ref_spp} spp ({args.ref_sampler}) ...")
    tmp = ref[: -len(".exr")] + ".tmp.exr"
    secs = run([args.bin, "render", scene, "--resolution", f"{args.res}x{args.res}", "--spp", str(args.ref_spp),
                "--pass-spp", str(max(1, args.ref_spp // 8)), "--seed", "1000003", "--sampler", args.ref_sampler,
                "--threads", str(args.threads), "--write-halves", "--no-log", "-o", tmp]
               + (["--integrator", integrator] if integrator else []))
    for suffix in (".half0.exr", ".half1.exr", ".exr"):  # the image last: it marks the cache entry complete
        os.replace(tmp[: -len(".exr")] + suffix, ref[: -len(".exr")] + suffix)
    log(f"{stem}: reference done in {secs:.0f} s")
    return ref


def read_log(path):
    """(# key=value metadata, rows as dicts) of a convergence log."""
    meta, lines = {}, []
    with open(path) as f:
        for line in f:
            if line.startswith("#"):
                if "=" in line:
                    k, v = line[1:].strip().split("=", 1)
                    meta[k.strip()] = v.strip()
            elif line.strip():
                lines.append(line)
    return meta, list(csv.DictReader(lines))


def measure(args, scene, ref, seed):
    """{passes: (estimate, true relMSE without the reference's noise, reliable)} of one render."""
    stem = os.path.splitext(os.path.basename(scene))[0]
    run_dir = os.path.join(args.out, "runs", args.sampler)
    os.makedirs(run_dir, exist_ok=True)
    out = os.path.join(run_dir, f"{stem}-seed{seed}.exr")
    csv_path = os.path.join(run_dir, f"{stem}-seed{seed}.csv")
    passes = max(args.passes)
    secs = run([args.bin, "render", scene, "--resolution", f"{args.res}x{args.res}",
                "--spp", str(passes * args.pass_spp), "--pass-spp", str(args.pass_spp), "--seed", str(seed),
                "--sampler", args.sampler, "--threads", str(args.threads), "--reference", ref,
                "--log", csv_path, "-o", out])
    meta, rows = read_log(csv_path)
    if "est_reliable" not in rows[0]:
        sys.exit(f"{csv_path}: the log has no est_reliable column (binary too old?)")
    self_noise = float(meta.get("reference_self_relmse") or 0.0)
    result = {}
    for r in rows:
        k = round(float(r["samples"]) / (args.res * args.res * args.pass_spp))
        if k in args.passes:
            est = float(r["est_relmse"]) if r["est_relmse"] else None
            result[k] = (est, float(r["relmse"]) - self_noise, r["est_reliable"] == "1")
    log(f"{stem}: seed {seed} done in {secs:.0f} s")
    return meta.get("integrator", "?"), self_noise, result


def cell(est, truth, reliable):
    if est is None:
        return "–"
    if truth <= 0:
        return "n/a"
    s = f"{est / truth:.2f}"
    return s if reliable else f"({s})"


def summary(stem, results, passes):
    """Counts over all seeds of one scene: the goals' two bounds."""
    unflagged = within_any = from8 = from8_ok = from8_flagged = 0
    for res in results.values():
        for k in passes:
            est, truth, ok = res.get(k, (None, 0, False))
            if est is None or truth <= 0:
                if k >= 8:
                    from8 += 1
                    from8_flagged += 1
                continue
            q = est / truth
            if ok:
                unflagged += 1
                within_any += ANY_PASS[0] <= q <= ANY_PASS[1]
            if k >= 8:
                from8 += 1
                from8_flagged += not ok
                from8_ok += ok and FROM_8[0] <= q <= FROM_8[1]
    return (f"**{stem}**: {within_any} of {unflagged} unflagged estimates within [{ANY_PASS[0]}, {ANY_PASS[1]}] "
            f"(any pass count); from 8 passes on, {from8_ok} of {from8} estimates unflagged and within "
            f"[{FROM_8[0]}, {FROM_8[1]}] ({from8_flagged} flagged)")


def git(*cmd):
    p = subprocess.run(["git", "-C", ROOT, *cmd], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    return p.stdout.strip()


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bin", default=os.path.join(ROOT, "build", "bin", "tessera"), help="the tessera binary")
    ap.add_argument("--out", default="/tmp/estimate_table", help="working folder (references are cached here)")
    ap.add_argument("--seeds", default="1,2,3", help="comma-separated seeds")
    ap.add_argument("--ref-spp", type=int, default=16384,
                    help="reference samples per pixel (its own noise should stay below 2%% of the errors at 256 spp)")
    ap.add_argument("--ref-sampler", default="sobol", help="the reference's sampler (its passes are whole replicates)")
    ap.add_argument("--res", type=int, default=128, help="image size (square)")
    ap.add_argument("--scenes", default=",".join(DEFAULT_SCENES), help="comma-separated scene files")
    ap.add_argument("--sampler", default="independent", choices=["independent", "sobol", "zsobol"])
    ap.add_argument("--pass-spp", type=int, default=8, help="samples per pass")
    ap.add_argument("--passes", default="1,2,4,8,16,32", help="pass counts to report")
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    args.bin = os.path.abspath(args.bin)
    args.out = os.path.abspath(args.out)
    args.passes = [int(x) for x in args.passes.split(",")]
    seeds = [int(x) for x in args.seeds.split(",")]
    scenes = [os.path.join(ROOT, s) if not os.path.isabs(s) else s for s in args.scenes.split(",")]

    head = ["scene", "integrator", "sampler", "passes", "spp", "true relMSE (mean)"] + [f"seed {s}" for s in seeds]
    table = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    notes, sums = [], []
    for scene in scenes:
        stem = os.path.splitext(os.path.basename(scene))[0]
        ref = reference(args, scene)
        results, integ, self_noise = {}, "?", 0.0
        for s in seeds:
            integ, self_noise, results[s] = measure(args, scene, ref, s)
        for k in args.passes:
            truths = [results[s][k][1] for s in seeds if k in results[s]]
            mean = sum(truths) / len(truths) if truths else float("nan")
            cells = [cell(*results[s][k]) if k in results[s] else "–" for s in seeds]
            table.append(f"| {stem} | {integ} | {args.sampler} | {k} | {k * args.pass_spp} | {mean:.3g} | "
                         + " | ".join(cells) + " |")
        last = max(args.passes)
        smallest = min(results[s][last][1] for s in seeds)
        share = self_noise / smallest if smallest > 0 else float("inf")
        notes.append(f"{stem}: reference self-relMSE {self_noise:.3g} = {100 * share:.1f}% of the smallest "
                     f"error compared ({smallest:.3g} at {last * args.pass_spp} spp)"
                     + ("" if share <= 0.02 else " — above 2%"))
        sums.append(summary(stem, results, args.passes))

    dirty = git("status", "--short", "--untracked-files=no", "--", "common", "render", "client")
    lines = [
        f"Estimate / true relMSE (`est_relmse` / (`relmse` − the reference's own noise)), by scene, passes of "
        f"{args.pass_spp} spp and seed; in brackets: flagged (`est_reliable` 0); `–`: no estimate yet.",
        "",
        f"Binary `{args.bin}`, built at `{git('log', '-1', '--oneline')}`"
        + (f" with uncommitted changes in: {', '.join(l.split()[-1] for l in dirty.splitlines())}" if dirty else "")
        + f". {args.res}×{args.res}, seeds {args.seeds}, {args.threads} thread(s).",
        "",
        *table,
        "",
        *[f"- {s}" for s in sums],
        "",
        f"References: {args.ref_spp} spp, sampler {args.ref_sampler}, seed 1000003, passes of "
        f"{max(1, args.ref_spp // 8)} with --write-halves; own noise (from the halves) subtracted:",
        "",
        *[f"- {n}" for n in notes],
        "",
        "Command: `" + " ".join(["bench/convergence/estimate_table.py", *sys.argv[1:]]) + "`",
    ]
    text = "\n".join(lines) + "\n"
    with open(os.path.join(args.out, f"table-{args.sampler}.md"), "w") as f:
        f.write(text)
    print(text, end="")


if __name__ == "__main__":
    main()
