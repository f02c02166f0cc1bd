#!/usr/bin/env python3
"""Equal-spp error of Tessera's direct-lighting estimator against Mitsuba 3's `direct`, one
sampling strategy at a time, both samplers independent: light sampling and BSDF sampling
with MIS (direct_mis; Mitsuba emitter_samples=1, bsdf_samples=1), light sampling alone
(direct_ems; 1, 0) and BSDF sampling alone (direct_mats; 0, 1). A strategy whose error
differs from Mitsuba's names the part of the estimator that does.

Runs on what `bench/compare.sh` left in OUT (default build/bench-compare): the diffuse
box at depth 2 (scenes/cbox/direct-d2-direct_mis.xml and its Mitsuba translation) and its
reference (ref-direct-*.exr with its halves, whose own noise is subtracted). Each figure is
the mean over SEEDS standalone renders of SPP samples per pixel: one render's relMSE moves
by about a tenth from seed to seed, more than the difference it looks for.

usage: bench/compare/strategies.py [--out OUT] [--spp 16] [--seeds 8] [--variant llvm_ad_rgb]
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

STRATEGIES = (  # Tessera integrator, Mitsuba emitter_samples, bsdf_samples
    ("direct_mis", 1, 1),
    ("direct_ems", 1, 0),
    ("direct_mats", 0, 1),
)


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


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default=os.path.join(ROOT, "build", "bench-compare"))
    ap.add_argument("--tessera", default=os.path.join(ROOT, "build", "bin", "tessera"))
    ap.add_argument("--spp", type=int, default=16)
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--variant", default="llvm_ad_rgb")
    a = ap.parse_args()
    scene = os.path.join(a.out, "scenes", "cbox", "direct-d2-direct_mis.xml")
    mscene = os.path.join(a.out, "scenes", "cbox", "direct-d2.mitsuba.xml")
    refs = [r for r in glob.glob(os.path.join(a.out, "ref-direct-*.exr")) if ".half" not in r]
    missing = [p for p in (scene, mscene, a.tessera) if not os.path.exists(p)]
    if missing or not refs:
        sys.exit("strategies: %s missing: run bench/compare.sh (its direct case) first"
                 % (", ".join(missing) or "the direct case's reference"))
    ref = max(refs, key=os.path.getmtime)
    noise = self_relmse(a.tessera, ref)
    log("reference %s, own noise %.3g" % (os.path.basename(ref), noise))
    rows = []
    for integrator, emitter, bsdf in STRATEGIES:
        ours = []
        for s in range(1, a.seeds + 1):
            out = os.path.join(a.out, "strategy-%s-%d.exr" % (integrator, s))
            run([a.tessera, "render", scene, "--integrator", integrator, "--spp", a.spp,
                 "--seed", s, "--no-log", "-o", out])
            ours.append(relmse(a.tessera, out, ref) - noise)
        variant = mitsuba_variant(mscene, emitter, bsdf)
        theirs = []
        try:
            for s in range(1, a.seeds + 1):
                r = mitsuba(sys.executable, variant, a.variant, ladder=str(a.spp), seed=1000 * s,
                            reference=ref)
                theirs.append(r["ladder"][0]["relmse"] - noise)
        finally:
            os.unlink(variant)
        t, m = statistics.mean(ours), statistics.mean(theirs)
        rows.append((integrator, emitter, bsdf, t, min(ours), max(ours), m, min(theirs),
                     max(theirs)))
        log("%s: Tessera %.4g, Mitsuba %.4g, ratio %.3f" % (integrator, t, m, t / m))
    print("| Tessera | Mitsuba `direct` (emitter, bsdf samples) | Tessera relMSE (min-max) "
          "| Mitsuba relMSE (min-max) | ratio |")
    print("|---|---|---|---|---|")
    for i, e, b, t, tlo, thi, m, mlo, mhi in rows:
        print("| %s | %d, %d | %.4g (%.3g-%.3g) | %.4g (%.3g-%.3g) | %.3f |"
              % (i, e, b, t, tlo, thi, m, mlo, mhi, t / m))


if __name__ == "__main__":
    main()
