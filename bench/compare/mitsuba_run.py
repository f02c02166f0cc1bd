#!/usr/bin/env python3
"""Renders a translated scene with Mitsuba 3 for bench/compare (one variant per process).

usage: mitsuba_run.py SCENE.xml VARIANT --ladder 1,2,4 [--reference REF.exr] [--warm]
                      [--repeat-spp N --repeat R] [--save OUT.exr] [--seed S]

--ladder: one standalone render per spp value (a new seed each), as a user would render at
that spp; each gives wall seconds, CPU seconds of this process (all threads) and, with
--reference, relMSE (mean over pixels and RGB channels of (x - r)^2 / (r^2 + 0.01), the
metric of `tessera diff`). Scene loading is outside the clock, as for Tessera's logs.
--warm renders the whole ladder once first, untimed, so that llvm_ad_rgb's kernels are
compiled and in Dr.Jit's cache. --repeat-spp/--repeat: R more renders at N spp for the
samples-per-CPU-second figure. Prints one JSON object, with the process's peak RSS.
"""
import argparse
import json
import resource
import sys
import time

import drjit as dr
import mitsuba as mi
import numpy as np


def relmse(x, r):
    return float(np.mean((x - r) ** 2 / (r * r + 0.01)))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("scene")
    ap.add_argument("variant")
    ap.add_argument("--ladder", default="")
    ap.add_argument("--reference")
    ap.add_argument("--warm", action="store_true")
    ap.add_argument("--repeat-spp", type=int, default=0)
    ap.add_argument("--repeat", type=int, default=0)
    ap.add_argument("--save")
    ap.add_argument("--seed", type=int, default=1000)
    a = ap.parse_args()
    mi.set_variant(a.variant)
    t0 = time.time()
    scene = mi.load_file(a.scene)
    load = time.time() - t0
    ref = None
    if a.reference:
        ref = np.array(mi.Bitmap(a.reference).convert(
            mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.Float32, srgb_gamma=False))[:, :, :3]
    ladder = [int(s) for s in a.ladder.split(",") if s]
    px = None

    def render(spp, seed):
        t, c = time.time(), time.process_time()
        img = mi.render(scene, seed=seed, spp=spp)
        x = np.array(img)[:, :, :3]  # forces evaluation (the JIT variants are lazy)
        return x, time.time() - t, time.process_time() - c

    out = {"variant": a.variant, "load_seconds": load, "ladder": [], "repeat": []}
    if a.warm:
        for i, spp in enumerate(ladder or [a.repeat_spp]):
            render(spp, a.seed + 500 + i)
    last = None
    for i, spp in enumerate(ladder):
        x, wall, cpu = render(spp, a.seed + i)
        px = x.shape[0] * x.shape[1]
        e = {"spp": spp, "seconds": wall, "cpu_seconds": cpu, "samples": px * spp}
        if ref is not None:
            e["relmse"] = relmse(x, ref)
        out["ladder"].append(e)
        last = x
    for i in range(a.repeat):
        x, wall, cpu = render(a.repeat_spp, a.seed + 100 + i)
        px = x.shape[0] * x.shape[1]
        out["repeat"].append({"spp": a.repeat_spp, "seconds": wall, "cpu_seconds": cpu,
                              "samples": px * a.repeat_spp})
    if a.save and last is not None:
        mi.Bitmap(last).write(a.save)
    out["threads"] = mi.Thread.thread_count() if hasattr(mi.Thread, "thread_count") else None
    # This process's peak resident set (Linux reports KiB): interpreter, Dr.Jit, the compiled
    # kernels and the scene, as a worker's VmHWM covers its whole process.
    out["peak_rss_bytes"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    json.dump(out, sys.stdout)
    return 0


if __name__ == "__main__":
    sys.exit(main())
