#!/usr/bin/env python3
"""Equal-spp error of Tessera against Mitsuba 3 over many seeds, one sampling strategy at a
time. The `direct` case: Tessera's direct-lighting estimator against Mitsuba's `direct`
on the diffuse box at depth 2: light sampling and BSDF sampling with MIS (direct_mis;
Mitsuba emitter_samples=1, bsdf_samples=1), light sampling alone (direct_ems; 1, 0) and
BSDF sampling alone (direct_mats; 0, 1). A strategy whose error differs from Mitsuba's names
the part of the estimator that does. The `cbox` case: path_mis against Mitsuba's `path` on
the Cornell box at depth 8, as the scenes are.

Runs on what `bench/compare.sh` left in OUT (default build/bench-compare): the case's
scene variant, its Mitsuba translation and its reference (ref-CASE-*.exr with its halves,
whose own noise is subtracted). Each figure is the mean over SEEDS standalone renders of SPP
samples per pixel: one render's relMSE moves by about a tenth from seed to seed on the
diffuse box (far more where caustics carry the error), more than the differences looked for.

--samplers TESSERA,MITSUBA compares other samplers the same way (sobol,multijitter: each
renderer's best; default independent,independent).

usage: bench/compare/strategies.py [--case direct|cbox] [--out OUT] [--spp 16] [--seeds 8]
                                   [--variant llvm_ad_rgb] [--samplers independent,independent]
(in the project's venv, which has Mitsuba 3)
"""
import argparse
import glob
import os
import statistics
import sys
import xml.etree.ElementTree as ET

from shell import ROOT, log, run  # first: it puts tools/python on the path
from renderers import mitsuba, relmse, self_relmse

# Per case: Tessera's scene, Mitsuba's, and the strategies: Tessera's integrator (None: the
# scene's) and the Mitsuba integrator's emitter and BSDF sample counts (None: as it is).
CASES = {
    "direct": ("direct-d2-direct_mis.xml", "direct-d2.mitsuba.xml",
               (("direct_mis", 1, 1), ("direct_ems", 1, 0), ("direct_mats", 0, 1))),
    "cbox": ("cbox-d8-path_mis.xml", "cbox-d8.mitsuba.xml", ((None, None, None),)),
}


def mitsuba_variant(scene, emitter, bsdf):
    """The Mitsuba scene beside the original (its mesh paths are absolute) with the direct
    integrator's sample counts set."""
    root = ET.parse(scene).getroot()
    it = root.find("integrator")
    if it is None or it.get("type") != "direct":
        sys.exit("strategies: %s has no direct integrator" % scene)
    for c in list(it):
        it.remove(c)
    ET.SubElement(it, "integer", name="emitter_samples", value=str(emitter))
    ET.SubElement(it, "integer", name="bsdf_samples", value=str(bsdf))
    out = scene.replace(".mitsuba.xml", "-e%d-b%d.mitsuba.xml" % (emitter, bsdf))
    ET.ElementTree(root).write(out)
    return out


def label(integrator, emitter, bsdf):
    return ("%s | %d, %d" % (integrator, emitter, bsdf) if integrator
            else "the scene's | the scene's")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--case", choices=sorted(CASES), default="direct")
    ap.add_argument("--out", default=os.path.join(ROOT, "build", "bench-compare"))
    ap.add_argument("--tessera", default=os.path.join(ROOT, "build", "bin", "tessera"))
    ap.add_argument("--spp", type=int, default=16)
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--variant", default="llvm_ad_rgb")
    ap.add_argument("--samplers", default="independent,independent")
    a = ap.parse_args()
    ours_sampler, their_sampler = (a.samplers.split(",") + [""])[:2]
    if not ours_sampler or not their_sampler:
        sys.exit("strategies: --samplers is TESSERA,MITSUBA, not '%s'" % a.samplers)
    tname, mname, strategies = CASES[a.case]
    scene = os.path.join(a.out, "scenes", "cbox", tname)
    mscene = os.path.join(a.out, "scenes", "cbox", mname)
    refs = [r for r in glob.glob(os.path.join(a.out, "ref-%s-*.exr" % a.case))
            if ".half" not in r]
    missing = [p for p in (scene, mscene, a.tessera) if not os.path.exists(p)]
    if missing or not refs:
        sys.exit("strategies: %s missing: run bench/compare.sh (its %s case) first"
                 % (", ".join(missing) or "the case's reference", a.case))
    ref = max(refs, key=os.path.getmtime)
    noise = self_relmse(a.tessera, ref)
    log("reference %s, own noise %.3g" % (os.path.basename(ref), noise))
    rows = []
    for integrator, emitter, bsdf in strategies:
        ours = []
        for s in range(1, a.seeds + 1):
            out = os.path.join(a.out, "strategy-%s-%s-%d.exr" % (a.case, integrator or "scene", s))
            cmd = [a.tessera, "render", scene, "--spp", a.spp, "--seed", s, "--sampler",
                   ours_sampler, "--no-log", "-o", out]
            run(cmd + (["--integrator", integrator] if integrator else []))
            ours.append(relmse(a.tessera, out, ref) - noise)
        variant = mitsuba_variant(mscene, emitter, bsdf) if integrator else mscene
        theirs = []
        try:
            for s in range(1, a.seeds + 1):
                r = mitsuba(sys.executable, variant, a.variant, ladder=str(a.spp), seed=1000 * s,
                            reference=ref, sampler=their_sampler)
                theirs.append(r["ladder"][0]["relmse"] - noise)
        finally:
            if variant != mscene:
                os.unlink(variant)
        t, m = statistics.mean(ours), statistics.mean(theirs)
        rows.append((label(integrator, emitter, bsdf), t, min(ours), max(ours), m, min(theirs),
                     max(theirs)))
        log("%s: Tessera %.4g, Mitsuba %.4g, ratio %.3f" % (integrator or a.case, t, m, t / m))
    log("samplers: Tessera %s, Mitsuba %s; %d seeds at %d spp" % (ours_sampler, their_sampler,
                                                                  a.seeds, a.spp))
    print("| Tessera | Mitsuba (emitter, bsdf samples) | Tessera relMSE (min-max) "
          "| Mitsuba relMSE (min-max) | ratio |")
    print("|---|---|---|---|---|")
    for what, t, tlo, thi, m, mlo, mhi in rows:
        print("| %s | %.4g (%.3g-%.3g) | %.4g (%.3g-%.3g) | %.3f |"
              % (what, t, tlo, thi, m, mlo, mhi, t / m))


if __name__ == "__main__":
    main()
