"""The scenes both renderers get: Nori variants with a box filter and a fixed depth, their
Mitsuba translations, the generated heavy scene, and the cases of part A."""
import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET

from shell import ROOT, digest, log, run


def variant(src, dst, depth, integrator="path_mis", resolution=None):
    """A copy of a Nori scene with a box filter, `integrator` with maxDepth `depth` (None:
    unlimited) and optionally a square resolution; mesh file names stay relative (dst sits
    beside a copy of the meshes)."""
    root = ET.fromstring(open(src, "rb").read().lstrip())
    for i in root.findall("integrator"):
        root.remove(i)
    integ = ET.Element("integrator", type=integrator)
    if depth is not None:
        ET.SubElement(integ, "integer", name="maxDepth", value=str(depth))
    root.insert(0, integ)
    cam = root.find("camera")
    for f in cam.findall("rfilter"):
        cam.remove(f)
    ET.SubElement(cam, "rfilter", type="box")
    if resolution:
        for i in cam.findall("integer"):
            if i.get("name") in ("width", "height"):
                i.set("value", str(resolution))
    ET.ElementTree(root).write(dst)


def mitsuba_scene(py, nori, dst, depth, extra=()):
    """`nori` translated for Mitsuba 3 (tools/mitsuba/nori2mitsuba.py), max_depth `depth`."""
    run([py, os.path.join(ROOT, "tools/mitsuba/nori2mitsuba.py"), nori, dst] + list(extra))
    root = ET.parse(dst).getroot()
    for i in root.iter("integer"):
        if i.get("name") == "max_depth":
            i.set("value", str(depth if depth is not None else -1))
    ET.ElementTree(root).write(dst)


RENDERER = "render"  # the renderer's sources


def renderer_key(tessera):
    """What a cached reference depends on: the git tree of the renderer's sources when they
    are committed, else the binary."""
    r = subprocess.run(["git", "-C", ROOT, "rev-parse", "HEAD:" + RENDERER], capture_output=True,
                       text=True)
    dirty = subprocess.run(["git", "-C", ROOT, "status", "--porcelain", RENDERER],
                           capture_output=True, text=True)
    if r.returncode == 0 and dirty.returncode == 0 and not dirty.stdout.strip():
        return RENDERER + " " + r.stdout.strip()
    return tessera


def prepare(out, quick):
    """Copies the Cornell box meshes and generates the heavy scene (once per generator
    version) under OUT/scenes; returns (cbox_dir, heavy_dir)."""
    sc = os.path.join(out, "scenes")
    cbox_dir, heavy_dir = os.path.join(sc, "cbox"), os.path.join(sc, "heavy")
    if not os.path.isdir(os.path.join(cbox_dir, "meshes")):
        shutil.copytree(os.path.join(ROOT, "scenes/cbox/meshes"), os.path.join(cbox_dir, "meshes"))
    gen = os.path.join(ROOT, "scenes/heavy/generate.py")
    stamp = os.path.join(heavy_dir, ".stamp")
    want = digest([gen])
    if not (os.path.exists(stamp) and open(stamp).read() == want):
        log("generating the heavy scene (scenes/heavy/generate.py)")
        run([sys.executable, gen, heavy_dir] + (["--stacks", "129"] if quick else []))
        open(stamp, "w").write(want)
    return cbox_dir, heavy_dir


def cases(cbox_dir, heavy_dir):
    """Part A's cases: (name, source scene, depth, Tessera integrators). The reference of a
    case is path_mis at the same depth. direct_mis converges to the depth-2 image (emission
    plus direct light), so it gets its own case on the diffuse box, where no specular chain
    makes the two differ. `sobol`: the integrators also rendered with the sobol sampler.
    `ref_factor` multiplies the reference's spp: on the diffuse box the QMC samplers' errors
    at 16 spp are 5-8x below the independent ones, and the reference's noise must stay below
    1% of them."""
    heavy = os.path.join(heavy_dir, "heavy.xml")
    tris = open(heavy).read().split(" triangles")[0].split()[-1]
    paths = ["path_mats", "path_ems", "path_mis"]
    return [
        dict(name="cbox", title="Cornell box (cbox.xml), depth 8",
             src=os.path.join(ROOT, "scenes/cbox/cbox.xml"), dir=cbox_dir, depth=8, tessera=paths,
             sobol=["path_mis"]),
        dict(name="heavy", title="heavy scene (%.2f M triangles), depth 8" % (int(tris) / 1e6),
             src=heavy, dir=heavy_dir, depth=8, tessera=paths, sobol=["path_mis"]),
        dict(name="direct", title="diffuse Cornell box, direct light (depth 2)",
             src=os.path.join(ROOT, "scenes/cbox/cbox-diffuse.xml"), dir=cbox_dir, depth=2,
             tessera=["direct_mis", "path_mis"], sobol=["direct_mis", "path_mis"], ref_factor=4),
    ]
