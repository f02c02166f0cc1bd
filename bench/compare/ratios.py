"""Part B: the ratios of docs/performance.md. Samples per CPU-second of path_mis against
llvm_ad_rgb (depth 8 and unlimited, both scenes, medians of several runs) and of direct_mis
against its `direct` integrator (the diffuse box), the raw Embree
microbenchmark against the integrator's counted rays (bench/embree), farm overhead and
scaling (bench/farm/farm_bench.py), merge throughput with 64 simulated workers
(tessera-bench-merge), bytes per tile, worker memory for the heavy scene, scene load + BVH
build against a raw Embree build, a fleet of simulated workers (tessera-bench-fleet) and a soak
of 10,000 small jobs (tessera-bench-soak). Every C++ bench hands its figures over as JSON."""
import json
import os
import sys
import xml.etree.ElementTree as ET

import convergence
import curves
import renderers
import scenes
from shell import ROOT, log, med, run


def direct_integrator(mscene):
    """Mitsuba's `direct` integrator in place of the translated `path`: one emitter and one
    BSDF sample per hit, weighted by MIS (its defaults), as direct_mis."""
    root = ET.parse(mscene).getroot()
    integ = root.find("integrator")
    integ.set("type", "direct")
    for child in list(integ):
        integ.remove(child)
    ET.ElementTree(root).write(mscene)


def samples_per_cpu_second(a, cases, res):
    """Samples per CPU-second of Tessera against llvm_ad_rgb: path_mis and `path` on the
    first two cases at depth 8 and unlimited; direct_mis and `direct` on the direct case."""
    top = convergence.ladder(a.quick)[0][-1]
    runs = [(c, depth, "path_mis") for c in cases[:2] if c["name"] != "direct"
            for depth in (8, None)]
    runs += [(c, 2, "direct_mis") for c in cases if c["name"] == "direct"]
    out = {}
    for c, depth, integrator in runs:
        direct = integrator == "direct_mis"
        tscene = os.path.join(c["dir"], "%s-d%s.xml" % (c["name"], depth or "inf"))
        scenes.variant(c["src"], tscene, None if direct else depth, integrator,
                       resolution=res if a.quick else None)
        mscene = tscene.replace(".xml", ".mitsuba.xml")
        scenes.mitsuba_scene(a.py, tscene, mscene, depth)
        if direct:
            direct_integrator(mscene)
        m = renderers.mitsuba(a.py, mscene, curves.LLVM, env=a.env, repeat_spp=top,
                              repeat=a.repeat, warm=True)
        m_runs = [r["samples"] / r["cpu_seconds"] for r in m["repeat"]]
        t_runs = []
        for i in range(a.repeat):
            img = os.path.join(a.out, "spc-%s-%s.exr" % (c["name"], depth or "inf"))
            last = renderers.tessera_render(a.tessera, tscene, img, top, top, 11 + i,
                                            log=img.replace(".exr", ".csv"))[-1]
            t_runs.append(last["samples"] / last["cpu_seconds"])
        key = "direct" if direct else "%s depth %s" % (c["name"], depth or "unlimited")
        out[key] = {"path_mis": med(t_runs), curves.LLVM: med(m_runs),
                    "ratio": med([t / mm for t, mm in zip(sorted(t_runs), sorted(m_runs))]),
                    "scene": c["name"], "mitsuba_peak_rss_bytes": m.get("peak_rss_bytes"),
                    "tessera_integrator": integrator,
                    "mitsuba_integrator": "direct" if direct else "path"}
        log("samples per CPU-second, %s: %s %.3g, %s %.3g, ratio %.2f" %
            (key, integrator, out[key]["path_mis"]["median"], curves.LLVM,
             out[key][curves.LLVM]["median"], out[key]["ratio"]["median"]))
    return out


def embree(a, cases):
    out = {}
    for c in cases[:2]:
        j = os.path.join(a.out, "embree-%s.json" % c["name"])
        cmd = [os.path.join(a.bin, "tessera-bench-embree"),
               "--scene", os.path.join(c["dir"], "%s-d8.xml" % c["name"]),
               "--threads", 2, "--spp", 2 if a.quick else 8, "--json", j]
        cmd += ["--quick"] if a.quick else ["--reps", 5, "--rays", 1 << 20]
        log(run(cmd).rstrip())
        out[c["name"]] = json.load(open(j))
    return out


def merge(a, res):
    rates = []
    j = os.path.join(a.out, "merge.json")
    for _ in range(a.repeat):
        log(run([os.path.join(a.bin, "tessera-bench-merge"), "--workers", 64, "--grpc",
                 "--width", res, "--height", res, "--tile", 32, "--spp", 64, "--pass-spp", 4,
                 "--border", 0, "--state", os.path.join(a.out, "merge-state"),
                 "--json", j]).rstrip())
        rates.append(json.load(open(j))["tiles_per_second"])
    return med(rates)


def farm(a, scene, spp, repeat, name, heavy=None):
    j = os.path.join(a.out, name)
    cmd = [sys.executable, os.path.join(ROOT, "bench/farm/farm_bench.py"), "--bin", a.bin,
           "--scene", scene, "--spp", spp, "--repeat", repeat, "--json", j]
    if heavy:
        cmd += ["--heavy", heavy, "--heavy-spp", 1]
    log(run(cmd).rstrip())
    return json.load(open(j))


# The fleet: simulated workers at 3-s units against one coordinator (the goals are stated for
# 1,000 and 3,000); the largest count is about what this 2-core machine holds. The coordinator
# runs on a CPU of its own (--pin), as on a farm, so that the simulated fleet's own CPU does
# not count in it; the largest fleet is run once more sharing the CPUs, for comparison. The
# counts with a goal run FLEET_RUNS times and keep the run of median coordinator CPU (the
# machine's speed moves from minute to minute), with every run's figure beside it.
FLEET_WORKERS = (100, 1000, 3000)
FLEET_GOALS = ("1000", "3000")
FLEET_RUNS = 3


def fleet(a):
    out = {}
    for n in FLEET_WORKERS + ("3000-shared",):
        j = os.path.join(a.out, "fleet-%s.json" % n)
        workers = int(str(n).split("-")[0])
        runs = []
        for _ in range(FLEET_RUNS if str(n) in FLEET_GOALS else 1):
            text = run([os.path.join(a.bin, "tessera-bench-fleet"), "--workers", workers,
                        "--unit-seconds", 3, "--seconds", 30, "--json"]
                       + ([] if str(n).endswith("shared") else ["--pin"]))
            runs.append(json.loads(text))
        runs.sort(key=lambda r: r["coordinator_cpu_cores"])
        r = dict(runs[len(runs) // 2])
        r["coordinator_cpu_cores_runs"] = [x["coordinator_cpu_cores"] for x in runs]
        open(j, "w").write(json.dumps(r, indent=1))
        out[str(n)] = r
        log("fleet, %s workers: %.3f cores (runs: %s), lease p99 %.1f ms, %d units, %d lost" %
            (n, r["coordinator_cpu_cores"],
             ", ".join("%.3f" % c for c in r["coordinator_cpu_cores_runs"]), r["lease_p99_ms"],
             r["units_done"], r["units_lost"]))
    return out


def soak(a):
    text = run([os.path.join(a.bin, "tessera-bench-soak"), "--jobs", 10000, "--retain-jobs", 100,
                "--sample-every", 1000, "--json"])
    open(os.path.join(a.out, "soak.json"), "w").write(text)
    r = json.loads(text)
    log("soak, %d jobs: %s (later peak minus earlier: RSS %.1f MiB, state %.1f MiB)" %
        (r["jobs_done"], r["verdict"], r["rss_growth_mib"], r["state_growth_mib"]))
    return r


def farm_guide(a):
    """A path_guided job on two workers: the guide's and the statistics' bytes per training
    iteration, the training's time and the workers' memory, beside path_mis."""
    text = run([sys.executable, os.path.join(ROOT, "bench/guiding/farm_guide.py"), "--bin", a.bin,
                "--work", os.path.join(a.out, "farm-guide")])
    open(os.path.join(a.out, "farm-guide.json"), "w").write(text)
    r = json.loads(text)
    g = r["path_guided"]
    log("farm guide: %d iterations, last guide %d bytes, training %.2f CPU-s, job %.1f s (path_mis %.1f s)"
        % (len(g["iterations"]), g["iterations"][-1]["guide_bytes"] if g["iterations"] else 0,
           g["training_cpu_seconds"], g["render_seconds"], r["path_mis"]["render_seconds"]))
    return r


def farm_parts(a, cbox_dir, heavy_dir, perf, res):
    """The farm's figures: the merge rate, overhead and scaling at 16 and 128 spp, worker
    memory, the fleet and the soak (what --farm-only reruns)."""
    perf["merge_tiles_per_second"] = merge(a, res)
    cbox = os.path.join(cbox_dir, "cbox-d8.xml")
    # A 16-spp job lasts one or two seconds, where one run of a shared machine's noise moves
    # the ratio by a tenth: the median of more runs.
    perf["farm"] = farm(a, cbox, 4 if a.quick else 16, 1 if a.quick else max(a.repeat, 9),
                        "farm.json", heavy=os.path.join(heavy_dir, "heavy-d8.xml"))
    # The same at a job size a farm is for: longer units, so the fixed cost per unit (two
    # calls, merge, encode) shows less.
    if not a.quick:
        perf["farm_large"] = farm(a, cbox, 128, a.repeat, "farm-128.json")
        perf["fleet"] = fleet(a)
        perf["soak"] = soak(a)
    perf["farm_guide"] = farm_guide(a)


def run_all(a, cases, summaries, res, cbox_dir, heavy_dir):
    perf = {"repeat": a.repeat}
    perf["samples_per_cpu_second"] = samples_per_cpu_second(a, cases, res)
    perf["time_to_equal_relmse"] = {s["name"]: {"ratio": s["time_to_llvm_error_ratio"],
                                                "extrapolated": s["time_to_llvm_error_extrapolated"]}
                                    for s in summaries}
    perf["embree"] = embree(a, cases)
    if a.skip_farm:
        perf["merge_tiles_per_second"] = merge(a, res)
    else:
        farm_parts(a, cbox_dir, heavy_dir, perf, res)
    return perf
