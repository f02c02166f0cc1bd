#!/usr/bin/env python3
"""Compares Tessera's path tracers with Mitsuba 3's `path` integrator on a Nori scene.

Usage: compare.py --tessera BIN --scene NORI.xml --work DIR [--spp N] [--size S]
                  [--integrators path_mis,...] [--check path_mis] [--factor F]

Both renderers use a box filter and render the scene twice with different seeds (Tessera
through a copy of the scene with <rfilter type="box"/>). With n_T = relMSE(T1, T2) and
n_M = relMSE(M1, M2), the noise of independent unbiased estimates predicts
relMSE(T, M) ~ (n_T + n_M) / 2; a bias adds to it. The check passes when the mean cross
relMSE of the checked integrator is below F times that prediction (default F = 1.5), and
when against Mitsuba's image of the mirrored camera (the converter's nori2015 convention)
it is far above it: the scene is asymmetric enough that a mirrored camera would fail.
Run inside the project venv (scripts/venv.sh tools/mitsuba/requirements.txt); exit 77 if Mitsuba is missing.
"""
import argparse
import json
import os
import subprocess
import sys
import xml.etree.ElementTree as ET

HERE = os.path.dirname(os.path.abspath(__file__))


def run(cmd):
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"compare: {' '.join(cmd)} failed:\n{r.stdout}{r.stderr}")
    return r.stdout


def relmse(tessera, a, b):
    return json.loads(run([tessera, "diff", a, b, "--json"]))["relmse"]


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
        print("SKIP: mitsuba is not installed in this Python (run scripts/venv.sh tools/mitsuba/requirements.txt)")
        return 77
    os.makedirs(a.work, exist_ok=True)
    base = os.path.dirname(os.path.abspath(a.scene))
    root = ET.fromstring(open(a.scene, "rb").read().lstrip())
    for s in root.iter("string"):
        if s.get("name") == "filename":
            s.set("value", os.path.join(base, s.get("value")))
    cam = root.find("camera")
    for f in cam.findall("rfilter"):
        cam.remove(f)
    ET.SubElement(cam, "rfilter", type="box")
    tscene = os.path.join(a.work, "tessera_box.xml")
    ET.ElementTree(root).write(tscene)
    mscene = os.path.join(a.work, "mitsuba.xml")
    run([sys.executable, os.path.join(HERE, "nori2mitsuba.py"), a.scene, mscene,
         "--spp", str(a.spp), "--width", str(a.size), "--height", str(a.size)])
    m = []
    for seed in (1, 2):
        out = os.path.join(a.work, f"mitsuba_{seed}.exr")
        run([sys.executable, os.path.join(HERE, "render_mitsuba.py"), mscene, out, str(seed)])
        m.append(out)
    n_m = relmse(a.tessera, m[0], m[1])
    mirrored_scene = os.path.join(a.work, "mitsuba_mirrored.xml")
    run([sys.executable, os.path.join(HERE, "nori2mitsuba.py"), a.scene, mirrored_scene,
         "--spp", str(a.spp), "--width", str(a.size), "--height", str(a.size),
         "--camera-convention", "nori2015"])
    mirrored = os.path.join(a.work, "mitsuba_mirrored.exr")
    run([sys.executable, os.path.join(HERE, "render_mitsuba.py"), mirrored_scene, mirrored, "1"])
    ok = True
    for integ in a.integrators.split(","):
        t = []
        for seed in (1, 2):
            out = os.path.join(a.work, f"{integ}_{seed}.exr")
            run([a.tessera, "render", tscene, "--integrator", integ, "--spp", str(a.spp),
                 "--seed", str(seed), "--threads", "2", "--resolution", f"{a.size}x{a.size}",
                 "-o", out])
            t.append(out)
        n_t = relmse(a.tessera, t[0], t[1])
        cross = 0.5 * (relmse(a.tessera, t[0], m[0]) + relmse(a.tessera, t[1], m[1]))
        expect = 0.5 * (n_t + n_m)
        verdict = ""
        if integ == a.check:
            passed = cross <= a.factor * expect
            mirror = relmse(a.tessera, t[0], mirrored)
            mirror_caught = mirror > 4 * a.factor * expect
            ok &= passed and mirror_caught
            verdict = " PASS" if passed else " FAIL"
            verdict += (f"; against the mirrored camera {mirror:.4g}" +
                        (" (caught)" if mirror_caught else " NOT CAUGHT: the scene is too symmetric"))
        print(f"{integ}: relMSE vs Mitsuba {cross:.4g} at {a.spp} spp "
              f"(noise prediction {expect:.4g}: Tessera {n_t:.4g}, Mitsuba {n_m:.4g}; "
              f"bound {a.factor:g}x){verdict}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
