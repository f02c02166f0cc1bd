#!/usr/bin/env python3
"""The `reference` test: Tessera's path tracers against Mitsuba 3's `path` on a Nori scene.

usage: reference.py --tessera BIN --scene NORI.xml --work DIR [--spp N] [--size S]
                    [--integrators path_mis,...] [--check path_mis] [--factor F]

Both renderers use a box filter and render the scene twice with different seeds. With
n_T = relMSE(T1, T2) and n_M = relMSE(M1, M2), the noise of independent unbiased estimates
predicts relMSE(T, M) ~ (n_T + n_M) / 2; a bias adds to it. The check passes when the mean
cross relMSE of the checked integrator is below F times that prediction (default F = 1.5),
and when against Mitsuba's image of the mirrored camera (the converter's nori2015
convention) it is far above it: the scene is asymmetric enough that a mirrored camera, the
mistake the orientation check exists for, would fail.
Run in the project venv (scripts/venv.sh tools/mitsuba/requirements.txt); exit 77 when
Mitsuba is missing.
"""
import argparse
import os
import sys
import xml.etree.ElementTree as ET

import renderers
from shell import ROOT, run


def tessera_scene(src, dst):
    """A copy of `src` with absolute mesh paths (it lives elsewhere) and a box filter."""
    base = os.path.dirname(os.path.abspath(src))
    root = ET.fromstring(open(src, "rb").read().lstrip())
    for s in root.iter("string"):
        if s.get("name") == "filename":
            s.set("value", os.path.join(base, s.get("value")))
    cam = root.find("camera")
    for f in cam.findall("rfilter"):
        cam.remove(f)
    ET.SubElement(cam, "rfilter", type="box")
    ET.ElementTree(root).write(dst)


def mitsuba_scene(src, dst, spp, size, *convention):
    run([sys.executable, os.path.join(ROOT, "tools/mitsuba/nori2mitsuba.py"), src, dst,
         "--spp", spp, "--width", size, "--height", size, *convention])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--tessera", required=True)
    ap.add_argument("--scene", required=True)
    ap.add_argument("--work", required=True)
    ap.add_argument("--spp", type=int, default=128)
    ap.add_argument("--size", type=int, default=64)
    ap.add_argument("--integrators", default="path_mats,path_ems,path_mis")
    ap.add_argument("--check", default="path_mis")
    ap.add_argument("--factor", type=float, default=1.5)
    a = ap.parse_args()
    try:
        import mitsuba  # noqa: F401
    except ImportError:
        print("SKIP: mitsuba is not installed in this Python "
              "(run scripts/venv.sh tools/mitsuba/requirements.txt)")
        return 77
    os.makedirs(a.work, exist_ok=True)
    tscene = os.path.join(a.work, "tessera_box.xml")
    tessera_scene(a.scene, tscene)
    mscene = os.path.join(a.work, "mitsuba.xml")
    mitsuba_scene(a.scene, mscene, a.spp, a.size)
    m = []
    for seed in (1, 2):
        out = os.path.join(a.work, "mitsuba_%d.exr" % seed)
        renderers.mitsuba(sys.executable, mscene, "scalar_rgb", ladder=a.spp, seed=seed, save=out)
        m.append(out)
    n_m = renderers.relmse(a.tessera, m[0], m[1])
    mirrored_scene = os.path.join(a.work, "mitsuba_mirrored.xml")
    mitsuba_scene(a.scene, mirrored_scene, a.spp, a.size, "--camera-convention", "nori2015")
    mirrored = os.path.join(a.work, "mitsuba_mirrored.exr")
    renderers.mitsuba(sys.executable, mirrored_scene, "scalar_rgb", ladder=a.spp, seed=1,
                      save=mirrored)
    ok = True
    for integ in a.integrators.split(","):
        t = []
        for seed in (1, 2):
            out = os.path.join(a.work, "%s_%d.exr" % (integ, seed))
            run([a.tessera, "render", tscene, "--integrator", integ, "--spp", a.spp, "--seed", seed,
                 "--threads", 2, "--resolution", "%dx%d" % (a.size, a.size), "-o", out])
            t.append(out)
        n_t = renderers.relmse(a.tessera, t[0], t[1])
        cross = 0.5 * (renderers.relmse(a.tessera, t[0], m[0]) +
                       renderers.relmse(a.tessera, t[1], m[1]))
        expect = 0.5 * (n_t + n_m)
        verdict = ""
        if integ == a.check:
            passed = cross <= a.factor * expect
            # The mirrored image differs by the scene's asymmetry, not by noise: it must stand
            # well clear of the bound, or the check above could not catch a mirrored camera.
            mirror = renderers.relmse(a.tessera, t[0], mirrored)
            mirror_caught = mirror > 4 * a.factor * expect
            ok &= passed and mirror_caught
            verdict = " PASS" if passed else " FAIL"
            verdict += "; against the mirrored camera %.4g%s" % (
                mirror, " (caught)" if mirror_caught else
                " NOT CAUGHT: the scene is too symmetric")
        print("%s: relMSE vs Mitsuba %.4g at %d spp (noise prediction %.4g: Tessera %.4g, "
              "Mitsuba %.4g; bound %gx)%s" % (integ, cross, a.spp, expect, n_t, n_m, a.factor,
                                              verdict))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
