#!/usr/bin/env python3
"""What training a path_guided job's guide across a farm costs: one coordinator and two
workers on this machine render SCENE with path_guided and then with path_mis (same size,
spp and seed), and it reports per training iteration the guide's bytes (the blob every
worker fetches once), the statistics' bytes (what the iteration's units sent instead of
tiles) and when the iteration was learnt, the training's CPU seconds, the job's wall time,
and the workers' peak memory (VmHWM) for each integrator. path_guided runs with `minGain`
0 unless --min-gain says otherwise, so that every iteration is trained and shipped whatever
the guide gains (the default, 0.3, leaves a guide that does not pay out after the third).
Prints one JSON object. Not a test: it asserts nothing.

  bench/guiding/farm_guide.py --bin build/bin [--scene scenes/cbox/cbox.xml] [--spp 256]
                              [--resolution 128x128] [--min-gain 0]
"""
import argparse
import json
import os
import re
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.normpath(os.path.join(HERE, "..", ".."))
sys.path.insert(0, os.path.join(REPO, "tests", "integration"))
import farm_harness  # noqa: E402
from guided_scene import guided_scene  # noqa: E402

LEARNT = re.compile(r"job=(\S+) event=guide-learnt iteration=(\d+)/(\d+) guide_bytes=(\d+) "
                    r"statistics_bytes=(\d+) job_seconds=([0-9.]+) seconds=([0-9.]+)")


def peak_mib(pid):
    for line in open("/proc/%d/status" % pid):
        k, _, v = line.partition(":")
        if k == "VmHWM":
            return int(v.split()[0]) / 1024.0
    return None


def run_job(f, a, integrator, seed):
    """One job on two fresh workers: its record, its wall time and the workers' peak memory."""
    for name in ("w1", "w2"):
        f.start_worker(name + integrator, threads=1)
    t0 = time.time()
    # The guided scene names its integrator: an --integrator override would take its defaults.
    scene, override = ((guided_scene(a.scene, f.path("guided-scene"), a.min_gain), ())
                       if integrator == "path_guided" else
                       (a.scene, ("--integrator", integrator)))
    job, _ = f.submit(scene, "--spp", a.spp, "--seed", seed, "--resolution", a.resolution,
                      *override, "-o", f.path(integrator + ".exr"), wait=True)
    wall = time.time() - t0
    peaks = [peak_mib(f.workers[n + integrator][0].pid) for n in ("w1", "w2")]
    for name in ("w1", "w2"):
        f.stop_worker(name + integrator)
    return job, f.job(job), wall, peaks


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", required=True)
    ap.add_argument("--work", default=os.path.join(REPO, "build", "bench-farm-guide"))
    ap.add_argument("--scene", default=os.path.join(REPO, "scenes", "cbox", "cbox.xml"))
    ap.add_argument("--spp", type=int, default=256)
    ap.add_argument("--resolution", default="128x128")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--min-gain", type=float, default=0.0)
    a = ap.parse_args()
    farm_harness.ARGS = argparse.Namespace(bin=os.path.abspath(a.bin), work=os.path.abspath(a.work))
    res = {"scene": os.path.relpath(a.scene, REPO), "spp": a.spp, "resolution": a.resolution,
           "workers": 2, "loadavg_start": open("/proc/loadavg").read().split()[:3]}
    f = farm_harness.Farm("farm-guide", ttl_ms=60000)
    try:
        job, j, wall, peaks = run_job(f, a, "path_guided", a.seed)
        iterations = []
        for m in LEARNT.finditer(open(f.coord_log).read()):
            if m.group(1) != job:
                continue
            iterations.append({"iteration": int(m.group(2)), "guide_bytes": int(m.group(4)),
                               "statistics_bytes": int(m.group(5)),
                               "learnt_at_seconds": float(m.group(6)),
                               "learn_seconds": float(m.group(7))})
        res["path_guided"] = {"iterations": iterations, "min_gain": a.min_gain,
                              "guide_left_out": bool(j.get("training_guide_left_out", False)),
                              "training_cpu_seconds": j["training_cpu_seconds"],
                              "render_seconds": j["render_seconds"], "wall_seconds": wall,
                              "worker_peak_mib": peaks}
        _, j2, wall2, peaks2 = run_job(f, a, "path_mis", a.seed)
        res["path_mis"] = {"render_seconds": j2["render_seconds"], "wall_seconds": wall2,
                           "worker_peak_mib": peaks2}
        f.stop()
    finally:
        farm_harness.kill_all()
    res["loadavg_end"] = open("/proc/loadavg").read().split()[:3]
    print(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
