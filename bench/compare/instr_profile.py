"""The profile beside the ratios: where one camera sample's instructions go, by stage of the
renderer (bench/profile/instructions.py under callgrind), for path_mis on both scenes with
the default (wavefront) core and, on the Cornell box, the scalar one for comparison (the heavy
scene's BVH build under callgrind takes minutes per run). Instruction counts do not
move with the load of a shared machine, so this part holds on any machine."""
import json
import os
import shutil

from shell import ROOT, log, run

SCRIPT = os.path.join(ROOT, "bench", "profile", "instructions.py")


def run_all(a, cbox_dir, heavy_dir):
    if not (shutil.which("valgrind") and shutil.which("callgrind_annotate")):
        log("profile: valgrind is not installed; the profile is left out")
        return None
    size, spp = (32, 2) if a.quick else (64, 8)
    out = {"size": size, "spp": spp, "scenes": {}}
    for name, scene in (("cbox", os.path.join(cbox_dir, "cbox-d8.xml")),
                        ("heavy", os.path.join(heavy_dir, "heavy-d8.xml"))):
        per = {}
        for core in ("wavefront", "scalar") if name == "cbox" else ("wavefront",):
            path = os.path.join(a.out, "profile-%s-%s.json" % (name, core))
            log("profile: %s, %s core, %dx%d at %d spp under callgrind" % (name, core, size, size, spp))
            run([a.py, SCRIPT, "--build", a.build, "--scene", scene, "--size", str(size),
                 "--spp", str(spp), "--integrator", "path_mis", "--render-core", core,
                 "--json", path])
            per[core] = json.load(open(path))
        out["scenes"][name] = per
    return out
