#!/usr/bin/env python3
"""Renders a translated scene with Mitsuba 3 for bench/compare (one variant per process).

usage: mitsuba_run.py SCENE.xml VARIANT --ladder 1,2,4 [--reference REF.exr] [--warm]
                      [--repeat-spp N --repeat R] [--save OUT.exr] [--seed S] [--sampler NAME]

--ladder: one standalone render per spp value (a new seed each), as a user would render at
that spp; each gives wall seconds, CPU seconds of this process (all threads) and, with
--reference, relMSE (mean over pixels and RGB channels of (x - r)^2 / (r^2 + 0.01), the
metric of `tessera diff`). Scene loading is outside the clock, as for Tessera's logs.
--warm renders the whole ladder once first, untimed, so that llvm_ad_rgb's kernels are
compiled and in Dr.Jit's cache. --sampler replaces the scene's sampler by one of Mitsuba's
(ldsampler, multijitter, orthogonal, ...); those round a sample count to what their
construction allows (a square, a power of two, a prime squared), so every step records the
spp actually rendered, steps that round to the same count are rendered once, and counts
rounded above the ladder's top are left out. --repeat-spp/--repeat: R more renders at N spp for the
samples-per-CPU-second figure. Prints one JSON object, with the process's peak RSS.
"""
import argparse
import json
import os
import resource
import sys
import tempfile
import time
import xml.etree.ElementTree as ET

import drjit as dr
import mitsuba as mi
import numpy as np


def relmse(x, r):
    return float(np.mean((x - r) ** 2 / (r * r + 0.01)))


def load_scene(path, sampler):
    """The scene, with its sensor's sampler type replaced by `sampler` (None: as it is). The
    edited copy sits beside the scene for the relative mesh paths and is removed after."""
    if not sampler:
        return mi.load_file(path)
    root = ET.parse(path).getroot()
    found = root.findall(".//sensor/sampler")
    if len(found) != 1:
        sys.exit("mitsuba_run: %s: expected one sensor sampler, found %d" % (path, len(found)))
    found[0].set("type", sampler)
    with tempfile.NamedTemporaryFile("wb", suffix=".xml", dir=os.path.dirname(os.path.abspath(path)),
                                     delete=False) as f:
        ET.ElementTree(root).write(f)
    try:
        return mi.load_file(f.name)
    finally:
        os.unlink(f.name)


def rendered_spp(scene, spp):
    """The sample count the scene's sampler renders when asked for `spp`."""
    s = scene.sensors()[0].sampler().clone()
    s.set_sample_count(spp)
    return s.sample_count()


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
    ap.add_argument("--sampler", help="replace the scene's sampler (a Mitsuba plugin name)")
    a = ap.parse_args()
    mi.set_variant(a.variant)
    # Mitsuba logs to stdout, where this prints its JSON; the samplers warn on every rounded
    # sample count.
    mi.set_log_level(mi.LogLevel.Error)
    t0 = time.time()
    scene = load_scene(a.scene, a.sampler)
    load = time.time() - t0
    ref = None
    if a.reference:
        ref = np.array(mi.Bitmap(a.reference).convert(
            mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.Float32, srgb_gamma=False))[:, :, :3]
    asked = [int(s) for s in a.ladder.split(",") if s]
    # Rounded counts above the ladder's top are left out (but never all of them): one
    # sampler's curve running further than the others' would lower the smallest error that
    # the reference's noise is held against.
    ladder = sorted({rendered_spp(scene, s) for s in asked})
    ladder = [n for n in ladder if n <= max(asked)] or ladder[:1]
    px = None

    def render(spp, seed):
        t, c = time.time(), time.process_time()
        img = mi.render(scene, seed=seed, spp=spp)
        x = np.array(img)[:, :, :3]  # forces evaluation (the JIT variants are lazy)
        return x, time.time() - t, time.process_time() - c

    out = {"variant": a.variant, "sampler": scene.sensors()[0].sampler().class_name(),
           "load_seconds": load, "ladder": [], "repeat": []}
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
