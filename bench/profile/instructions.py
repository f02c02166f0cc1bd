#!/usr/bin/env python3
"""Where a local render's instructions go, per camera sample, by stage of the renderer.

usage: bench/profile/instructions.py [--build build] [--scene scenes/cbox/cbox.xml]
                                     [--size 96] [--spp 8] [--integrator NAME]
                                     [--render-core wavefront|scalar] [--json OUT.json]

Runs `tessera render` single-threaded under valgrind's callgrind twice, each time in one pass:
the image asked for, and the same image at half its spp. The difference, divided by the
difference in camera samples, is what one more sample costs: start-up, scene load, the
per-pixel work of merging a pass, estimating its error and writing the image are the same in
both runs and drop out (at the bench's passes of 32 spp and more they are a small share of a
sample's cost, and a profile at few samples per pass would count them as if per sample). Each function's own
instructions (not its callees') are put in one stage by its name; code inlined into the
path loop counts as the path loop's. Instruction counts, unlike times, do not change with
the load of a shared machine; they do not show cache misses or how many instructions a
cycle retires, so read them beside the samples per CPU-second of bench/compare.sh.
"""
import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile

# Stage and the pattern of the function names that belong to it, first match wins. Library
# patterns are matched against the whole line (the object file is in brackets); the others
# against the function's qualified name alone, without its parameter list, so that a function
# taking a BSDF is not counted as the BSDF's.
LIBRARY_STAGES = [
    ("Embree traversal", r"libembree"),
]
STAGES = [
    ("hit records (Accel::fill)", r"Accel::fill|fillRecords|FillHits|hit_kernels"),
    ("ray packets in and out", r"loadPacket|storeHits|Accel::intersect$|Accel::occluded$"),
    ("sample numbers", r"::values$|::value$|::prepare$|Values$|makeSampleId|sample_kernels"),
    ("film splat", r"splat|Filter::eval|sampleFilm|addSample|expf"),
    ("emitter test of last segments", r"EmitterTriangles|emitter_kernels|mayHit"),
    ("light sampling", r"sampleLights?$|finishLight|samplePosition|Emitter|AreaLight|PointLight"
     r"|sampleEmitter|DiscretePDF|squareToUniformTriangle|traceShadows"),
    ("BSDF", r"BatchedBSDF|BSDF|Bsdfs$|Diffuse|Dielectric|Microfacet|Mirror|warp::|sincosf"),
    ("camera rays", r"Perspective|Transform::"),
    ("path loop (inlined vector math, MIS, ray spawning)",
     r"runPaths|PathTracer|PathStages|renderRows|renderTile|Li$|continuePath|russianRoulette"
     r"|hitRadiance|offsetRayOrigin|leavingSide|spawnRay|SpawnRays|spawn_kernels"),
    ("image and error estimate", r"ErrorEstimator|Accumulator|WeightedTile|MergeBuffer"),
]


def function_name(entry):
    """The qualified name of a callgrind_annotate entry "file:name(params) [object]"."""
    name = entry.split(":", 1)[1] if not entry.startswith("???:") else entry[4:]
    name = re.sub(r"\s*\[[^\]]*\]$", "", name).replace("(anonymous namespace)", "{anon}")
    # Cut the parameter list: the first "(" outside template arguments (operator() aside).
    depth = 0
    for i, c in enumerate(name):
        if c == "<":
            depth += 1
        elif c == ">":
            depth -= 1
        elif c == "(" and depth == 0 and not name[:i].endswith("operator"):
            return name[:i]
    return name


def callgrind(tessera, scene, size, spp, extra, work):
    out = os.path.join(work, "cg.%dx%d" % (size, spp))
    cmd = ["valgrind", "--tool=callgrind", "--callgrind-out-file=" + out, tessera, "render", scene,
           "--threads", "1", "--no-log", "-o", os.path.join(work, "o.exr"),
           "--resolution", "%dx%d" % (size, size), "--spp", str(spp), "--pass-spp", str(spp)]
    cmd += extra
    r = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    if r.returncode != 0:
        sys.exit("instructions: %s failed:\n%s" % (" ".join(cmd), r.stderr[-2000:]))
    ann = subprocess.run(["callgrind_annotate", "--auto=no", "--threshold=100", out],
                         capture_output=True, text=True, check=True).stdout
    funcs = {}
    total = 0
    for line in ann.splitlines():
        m = re.match(r"\s*([\d,]+)\s+(?:\([^)]*\)\s+)?(.*)", line)
        if not m:
            continue
        n = int(m.group(1).replace(",", ""))
        if "PROGRAM TOTALS" in m.group(2):
            total = n
        elif ":" in m.group(2):
            funcs[m.group(2)] = funcs.get(m.group(2), 0) + n
    return total, funcs


def stages(funcs):
    s = {}
    for entry, n in funcs.items():
        name = function_name(entry)
        for stage, pat in LIBRARY_STAGES:
            if re.search(pat, entry):
                break
        else:
            for stage, pat in STAGES:
                if re.search(pat, name):
                    break
            else:
                stage = "other (libc, allocation, the rest)"
        s[stage] = s.get(stage, 0) + n
    return s


def main():
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--build", default=os.path.join(root, "build"))
    ap.add_argument("--scene", default=os.path.join(root, "scenes/cbox/cbox.xml"))
    ap.add_argument("--size", type=int, default=96)
    ap.add_argument("--spp", type=int, default=8)
    ap.add_argument("--integrator")
    ap.add_argument("--render-core", choices=["wavefront", "scalar"], default="wavefront")
    ap.add_argument("--json")
    a = ap.parse_args()
    for tool in ("valgrind", "callgrind_annotate"):
        if not shutil.which(tool):
            sys.exit("instructions: %s is not installed (Debian package valgrind)" % tool)
    tessera = os.path.join(a.build, "bin", "tessera")
    if not os.path.exists(tessera):
        sys.exit("instructions: %s not found (build the release preset first)" % tessera)
    extra = ["--render-core", a.render_core]
    if a.integrator:
        extra += ["--integrator", a.integrator]
    if a.spp < 2:
        sys.exit("instructions: --spp must be at least 2 (the second run renders half of it)")
    half = a.spp // 2
    with tempfile.TemporaryDirectory() as work:
        big_total, big = callgrind(tessera, a.scene, a.size, a.spp, extra, work)
        small_total, small = callgrind(tessera, a.scene, a.size, half, extra, work)
    samples = a.size * a.size * (a.spp - half)
    sb, ss = stages(big), stages(small)
    per = {k: (sb.get(k, 0) - ss.get(k, 0)) / samples for k in set(sb) | set(ss)}
    total = (big_total - small_total) / samples
    print("%s, %dx%d at %d spp, %s core, one thread: %.0f instructions per camera sample"
          % (os.path.relpath(a.scene, root), a.size, a.size, a.spp, a.render_core, total))
    for k, v in sorted(per.items(), key=lambda kv: -kv[1]):
        print("  %-52s %7.0f  %5.1f%%" % (k, v, 100 * v / total))
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"scene": a.scene, "size": a.size, "spp": a.spp, "core": a.render_core,
                       "instructions_per_sample": total, "stages": per}, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
