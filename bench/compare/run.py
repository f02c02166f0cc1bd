#!/usr/bin/env python3
"""Tessera against Mitsuba 3 and against Embree, in one run on one machine (issues 5 and 9).

Run through bench/compare.sh (it builds release, installs libllvm19 and the venv); usage:
  run.py --build BUILD --out OUT [--quick] [--docs] [--skip-farm] [--new-reference]

A. relMSE against seconds (issue 5): for each case (scene + path depth), Tessera's integrator
   families and Mitsuba 3 `llvm_ad_rgb` and `scalar_rgb` at an spp ladder (one standalone
   render per step and renderer, scene loading outside the clock), all against ONE
   reference per case: a high-spp Tessera path_mis render whose own noise (from its halves)
   must be below 1% of the smallest error reported. Box filter on both sides. Writes
   OUT/compare.csv, OUT/compare.md (table) and OUT/compare.png (plot).
B. Ratios (issue 9): samples per CPU-second of path_mis against llvm_ad_rgb (depth 8 and
   unlimited, both scenes, medians of several runs), time to equal relMSE, the raw Embree
   microbenchmark against the integrator's counted rays (bench/embree), farm overhead and
   scaling (bench/farm/farm_bench.py), merge throughput with 64 simulated workers
   (tessera-bench-merge), bytes per tile, worker memory for the heavy scene, scene load +
   BVH build against a raw Embree build. Writes OUT/performance.md and OUT/performance.json.
--docs copies the tables and the plot into docs/ (convergence/mitsuba/, performance/).
"""
import argparse
import csv
import hashlib
import json
import math
import os
import shutil
import statistics
import subprocess
import sys
import time
import xml.etree.ElementTree as ET

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
HERE = os.path.dirname(os.path.abspath(__file__))


def log(msg):
    print(msg, flush=True)


def run(cmd, env=None, capture=True):
    cmd = [str(c) for c in cmd]
    r = subprocess.run(cmd, capture_output=capture, text=True, env=env)
    if r.returncode != 0:
        sys.exit("compare: %s failed (%d):\n%s%s" % (" ".join(cmd), r.returncode,
                                                    r.stdout or "", r.stderr or ""))
    return r.stdout


# ---------------------------------------------------------------- scenes

def variant(src, dst, depth, integrator="path_mis"):
    """A copy of a Nori scene with a box filter and the integrator's maxDepth set; mesh file
    names stay relative (dst sits beside a copy of the meshes)."""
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
    ET.ElementTree(root).write(dst)


def mitsuba_scene(py, nori, dst, depth):
    run([py, os.path.join(ROOT, "tools/mitsuba/nori2mitsuba.py"), nori, dst])
    root = ET.parse(dst).getroot()
    for i in root.iter("integer"):
        if i.get("name") == "max_depth":
            i.set("value", str(depth if depth is not None else -1))
    ET.ElementTree(root).write(dst)


def digest(paths):
    h = hashlib.sha256()
    for p in paths:
        h.update(open(p, "rb").read() if os.path.exists(p) else p.encode())
    return h.hexdigest()[:16]


def renderer_key(tessera):
    r = subprocess.run(["git", "-C", ROOT, "rev-parse", "HEAD:worker/src"], capture_output=True, text=True)
    dirty = subprocess.run(["git", "-C", ROOT, "status", "--porcelain", "worker/src"],
                           capture_output=True, text=True)
    if r.returncode == 0 and dirty.returncode == 0 and not dirty.stdout.strip():
        return "worker/src " + r.stdout.strip()
    return tessera


# ---------------------------------------------------------------- curves and summaries

def loglog_at(pts, t):
    """relMSE at time t, linear in log-log between the points around t (None outside). The
    last such pair counts: on a loaded machine a standalone render at more spp can finish
    sooner than the one before it, and the later point carries the lower error."""
    if pts and t == pts[-1][0]:
        return pts[-1][1]
    for (t0, e0), (t1, e1) in reversed(list(zip(pts, pts[1:]))):
        if t0 <= t <= t1:
            if t1 == t0:
                return e0
            f = (math.log(t) - math.log(t0)) / (math.log(t1) - math.log(t0))
            return math.exp(math.log(e0) + f * (math.log(e1) - math.log(e0)))
    return None


def time_to(pts, target):
    """First crossing of `target`, linear in log-log; beyond the curve, extrapolated from
    the last point with slope -1 (flagged)."""
    for (t0, e0), (t1, e1) in zip(pts, pts[1:]):
        if e0 >= target >= e1 and e0 != e1:
            f = (math.log(target) - math.log(e0)) / (math.log(e1) - math.log(e0))
            return math.exp(math.log(t0) + f * (math.log(t1) - math.log(t0))), False
    if pts and pts[0][1] <= target:
        return pts[0][0], False
    t, e = pts[-1]
    return t * e / target, True


def slope(pts):
    p = pts[1:] if len(pts) >= 3 else pts
    xs = [math.log(t) for t, _ in p]
    ys = [math.log(e) for _, e in p]
    mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
    sxx = sum((x - mx) ** 2 for x in xs)
    return sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sxx if sxx > 0 else float("nan")


def read_log(path):
    with open(path) as f:
        rows = [r for r in csv.DictReader(line for line in f if not line.startswith("#"))]
    return [{"seconds": float(r["seconds"]), "cpu_seconds": float(r["cpu_seconds"]),
             "spp": float(r["spp"]), "samples": int(r["samples"]), "relmse": float(r["relmse"])}
            for r in rows]


def tessera_render(a, scene, out, spp, pass_spp, seed, reference=None, halves=False, threads=2):
    # No --integrator: an overridden integrator loses its parameters (maxDepth); each
    # integrator gets its own scene variant instead.
    cmd = [a.tessera, "render", scene, "--spp", spp,
           "--pass-spp", pass_spp, "--seed", seed, "--threads", threads, "-o", out]
    if reference:
        cmd += ["--reference", reference, "--log", out.replace(".exr", ".convergence.csv")]
    else:
        cmd += ["--no-log"]
    if halves:
        cmd += ["--write-halves"]
    return run(cmd)


def self_relmse(a, ref):
    """The reference's own expected relMSE from its halves: relMSE(h0, h1) / 4 for equal
    halves (docs/convergence.md, 'Reference noise')."""
    h = json.loads(run([a.tessera, "diff", ref.replace(".exr", ".half0.exr"),
                        ref.replace(".exr", ".half1.exr"), "--json"]))
    return h["relmse"] / 4


def mitsuba(a, scene, variant_name, **kw):
    cmd = [a.py, os.path.join(HERE, "mitsuba_run.py"), scene, variant_name]
    for k, v in kw.items():
        if v is True:
            cmd.append("--" + k.replace("_", "-"))
        elif v not in (None, False):
            cmd += ["--" + k.replace("_", "-"), v]
    return json.loads(run(cmd, env=a.env))


def med(xs):
    return {"median": statistics.median(xs), "min": min(xs), "max": max(xs)}


# ---------------------------------------------------------------- main

def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--build", default=os.path.join(ROOT, "build"))
    ap.add_argument("--out")
    ap.add_argument("--quick", action="store_true", help="smoke run: 64x64, few spp")
    ap.add_argument("--docs", action="store_true", help="copy tables and plot into docs/")
    ap.add_argument("--skip-farm", action="store_true")
    ap.add_argument("--new-reference", action="store_true",
                    help="render the references even when a cached one matches")
    ap.add_argument("--repeat", type=int, default=3, help="runs per ratio (median, min-max)")
    ap.add_argument("--from-json", action="store_true",
                    help="only rewrite the tables and the plot from OUT/performance.json")
    a = ap.parse_args()
    a.out = a.out or os.path.join(a.build, "bench-compare" + ("-quick" if a.quick else ""))
    a.tessera = os.path.join(a.build, "bin", "tessera")
    a.py = sys.executable
    a.renderer_key = renderer_key(a.tessera)
    a.env = dict(os.environ)
    os.makedirs(a.out, exist_ok=True)
    if a.from_json:
        results = json.load(open(os.path.join(a.out, "performance.json")))
        cv = curves_from_csv(os.path.join(a.out, "compare.csv"))
        for c in results["cases"]:
            c.update(summarize(cv[c["name"]], c["reference_self_relmse"]))
        write_compare_md(a, results)
        plot(a, results)
        write_performance_md(a, results)
        if a.docs:
            copy_docs(a)
        return 0
    t_start = time.time()
    load_before = os.getloadavg()

    # Cases: (name, source scene, depth, Tessera integrators). The reference of a case is
    # path_mis at the same depth. direct_mis converges to the depth-2 image (emission plus
    # direct light), so it gets its own case on the diffuse box, where no specular chain
    # makes the two differ.
    sc = os.path.join(a.out, "scenes")
    cbox_dir, heavy_dir = os.path.join(sc, "cbox"), os.path.join(sc, "heavy")
    if not os.path.isdir(os.path.join(cbox_dir, "meshes")):
        shutil.copytree(os.path.join(ROOT, "scenes/cbox/meshes"), os.path.join(cbox_dir, "meshes"))
    gen = os.path.join(ROOT, "scenes/heavy/generate.py")
    stamp = os.path.join(heavy_dir, ".stamp")
    want = digest([gen])
    if not (os.path.exists(stamp) and open(stamp).read() == want):
        log("generating the heavy scene (scenes/heavy/generate.py)")
        stacks = ["--stacks", "129"] if a.quick else []
        run([sys.executable, gen, heavy_dir] + stacks)
        open(stamp, "w").write(want)
    res = 64 if a.quick else 256
    tris = open(os.path.join(heavy_dir, "heavy.xml")).read().split(" triangles")[0].split()[-1]
    cases = [
        dict(name="cbox", title="Cornell box (cbox.xml), depth 8", src=os.path.join(ROOT, "scenes/cbox/cbox.xml"),
             dir=cbox_dir, depth=8, tessera=["path_mats", "path_ems", "path_mis"]),
        dict(name="heavy", title="heavy scene (%.2f M triangles), depth 8" % (int(tris) / 1e6),
             src=os.path.join(heavy_dir, "heavy.xml"), dir=heavy_dir, depth=8,
             tessera=["path_mats", "path_ems", "path_mis"]),
        dict(name="direct", title="diffuse Cornell box, direct light (depth 2)",
             src=os.path.join(ROOT, "scenes/cbox/cbox-diffuse.xml"), dir=cbox_dir, depth=2,
             tessera=["direct_mis", "path_mis"]),
    ]
    # Ladder: standalone renders at 1, 2, 4, ... top spp. Reference: ref_spp, so that its own
    # noise is ~top/ref_spp of the error at `top` (below 1% needs ref_spp > 100 top).
    top = 4 if a.quick else 16
    ref_spp = 256 if a.quick else 2560
    ladder = [s for s in (1, 2, 4, 8, 16, 32, 64) if s <= top]
    llvm = "llvm_ad_rgb"
    results = {"cases": [], "quick": a.quick, "resolution": res}
    rows = []  # compare.csv
    for c in cases:
        base = os.path.join(c["dir"], "%s-d%s" % (c["name"], c["depth"]))
        tscene = base + ".xml"
        variant(c["src"], tscene, c["depth"])
        if a.quick:
            root = ET.parse(tscene).getroot()
            for i in root.find("camera").findall("integer"):
                i.set("value", str(res))
            ET.ElementTree(root).write(tscene)
        mscene = base + ".mitsuba.xml"
        mitsuba_scene(a.py, tscene, mscene, c["depth"])
        # Reference, cached by scene content, spp and the renderer's source tree (the git
        # tree id of worker/src; without git, the binary): a rebuild of the same renderer
        # keeps it, a change of the renderer renders it again.
        meshes = sorted(os.path.join(c["dir"], "meshes", f) for f in os.listdir(os.path.join(c["dir"], "meshes")))
        key = digest([tscene] + meshes + [a.renderer_key]) + "-%d" % ref_spp
        ref = os.path.join(a.out, "ref-%s-%s.exr" % (c["name"], key))
        if a.new_reference or not os.path.exists(ref.replace(".exr", ".half1.exr")):
            log("%s: reference, path_mis %d spp ..." % (c["name"], ref_spp))
            t0 = time.time()
            tessera_render(a, tscene, ref, ref_spp, ref_spp // 8, 1000003, halves=True)
            log("  %.0f s" % (time.time() - t0))
        ref_self = self_relmse(a, ref)
        curves = {}
        for integ in c["tessera"]:
            out = os.path.join(a.out, "%s-%s.exr" % (c["name"], integ))
            iscene = "%s-%s.xml" % (base, integ)
            variant(tscene, iscene, None if integ.startswith("direct") else c["depth"], integ)
            # Standalone renders at each ladder step (one pass each), like the Mitsuba
            # side: a render in passes of 1 spp would pay a pass barrier per point.
            pts = []
            for i, spp in enumerate(ladder):
                tessera_render(a, iscene, out, spp, spp, 7 + 1000 * i, reference=ref)
                pts += read_log(out.replace(".exr", ".convergence.csv"))
            curves[integ] = pts
        for v in (llvm, "scalar_rgb"):
            save = os.path.join(a.out, "%s-%s.exr" % (c["name"], v))
            m = mitsuba(a, mscene, v, ladder=",".join(map(str, ladder)), reference=ref,
                        warm=(v == llvm), save=save)
            curves["mitsuba " + v] = m["ladder"]
            # The numpy metric against `tessera diff` on the last image: the same number.
            d = json.loads(run([a.tessera, "diff", save, ref, "--json"]))["relmse"]
            if abs(d - m["ladder"][-1]["relmse"]) > 1e-3 * d + 1e-9:
                sys.exit("compare: relMSE of %s disagrees with tessera diff: %g vs %g" %
                         (save, m["ladder"][-1]["relmse"], d))
        for name, pts in curves.items():
            for i, r in enumerate(pts):
                rows.append([c["name"], name, i, r["seconds"], r["cpu_seconds"], r["spp"],
                             r["samples"], r["relmse"]])
        case = dict(name=c["name"], title=c["title"], depth=c["depth"], reference_spp=ref_spp,
                    reference_self_relmse=ref_self)
        case.update(summarize(curves, ref_self))
        tmax, emin, table = case["t_equal"], case["smallest_error"], case["table"]
        results["cases"].append(case)
        log("%s: reference self-relMSE %.3g (%.2f%% of the smallest error %.3g)%s" %
            (c["name"], ref_self, 100 * ref_self / emin, emin,
             "" if case["reference_ok"] else "  ** above 1%: raise ref_spp **"))
        for t in table:
            log("  %-22s relMSE %.4g at %.3g s, %.4g at %.3g s, efficiency %.4g, slope %.2f" %
                (t["curve"], t["final"], t["seconds"], t["at_t"] or float("nan"), tmax, t["eff"],
                 t["slope"]))
    with open(os.path.join(a.out, "compare.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["case", "curve", "point", "seconds", "cpu_seconds", "spp", "samples", "relmse"])
        w.writerows(rows)
    write_compare_md(a, results)
    plot(a, results)

    # ------------------------------------------------------------ B. issue 9 ratios
    perf = {"repeat": a.repeat}
    spc = {}
    for c in cases[:2]:
        for depth in (8, None):
            tscene = os.path.join(c["dir"], "%s-d%s.xml" % (c["name"], depth or "inf"))
            variant(c["src"], tscene, depth)
            if a.quick:
                root = ET.parse(tscene).getroot()
                for i in root.find("camera").findall("integer"):
                    i.set("value", str(res))
                ET.ElementTree(root).write(tscene)
            mscene = tscene.replace(".xml", ".mitsuba.xml")
            mitsuba_scene(a.py, tscene, mscene, depth)
            t_runs, m_runs = [], []
            m = mitsuba(a, mscene, llvm, repeat_spp=top, repeat=a.repeat, warm=True)
            m_runs = [r["samples"] / r["cpu_seconds"] for r in m["repeat"]]
            for i in range(a.repeat):
                out = os.path.join(a.out, "spc-%s-%s.exr" % (c["name"], depth or "inf"))
                lg = out.replace(".exr", ".csv")
                run([a.tessera, "render", tscene, "--spp", top, "--pass-spp", top, "--seed", 11 + i,
                     "--threads", 2, "--log", lg, "-o", out])
                last = read_log_any(lg)
                t_runs.append(last["samples"] / last["cpu_seconds"])
            key = "%s depth %s" % (c["name"], depth or "unlimited")
            spc[key] = {"path_mis": med(t_runs), llvm: med(m_runs),
                        "ratio": med([t / mm for t, mm in zip(sorted(t_runs), sorted(m_runs))]),
                        "scene": c["name"], "mitsuba_peak_rss_bytes": m.get("peak_rss_bytes")}
            log("samples per CPU-second, %s: path_mis %.3g, %s %.3g, ratio %.2f" %
                (key, spc[key]["path_mis"]["median"], llvm, spc[key][llvm]["median"],
                 spc[key]["ratio"]["median"]))
    perf["samples_per_cpu_second"] = spc
    perf["time_to_equal_relmse"] = {c["name"]: {"ratio": c["time_to_llvm_error_ratio"],
                                                "extrapolated": c["time_to_llvm_error_extrapolated"]}
                                    for c in results["cases"]}
    emb = {}
    for c in cases[:2]:
        tscene = os.path.join(c["dir"], "%s-d8.xml" % c["name"])
        j = os.path.join(a.out, "embree-%s.json" % c["name"])
        cmd = [os.path.join(a.build, "bin", "tessera-bench-embree"), "--scene", tscene,
               "--threads", 2, "--spp", 2 if a.quick else 8, "--json", j]
        cmd += ["--quick"] if a.quick else ["--reps", 5, "--rays", 1 << 20]
        log(run(cmd).rstrip())
        emb[c["name"]] = json.load(open(j))
    perf["embree"] = emb
    mj = []
    for i in range(a.repeat):
        o = run([os.path.join(a.build, "bin", "tessera-bench-merge"), "--workers", 64, "--grpc",
                 "--width", res, "--height", res, "--tile", 32, "--spp", 64, "--pass-spp", 4,
                 "--border", 0, "--state", os.path.join(a.out, "merge-state")])
        mj.append(float(o.split("tiles/s")[0].split()[-1]))
        log(o.rstrip())
    perf["merge_tiles_per_second"] = med(mj)
    if not a.skip_farm:
        fj = os.path.join(a.out, "farm.json")
        farm = [sys.executable, os.path.join(ROOT, "bench/farm/farm_bench.py"), "--bin",
                os.path.join(a.build, "bin"), "--scene", os.path.join(cbox_dir, "cbox-d8.xml"),
                "--spp", 4 if a.quick else 16, "--repeat", 1 if a.quick else a.repeat,
                "--heavy", os.path.join(heavy_dir, "heavy-d8.xml"), "--heavy-spp", 1, "--json", fj]
        log(run(farm).rstrip())
        perf["farm"] = json.load(open(fj))
        # The same at a job size a farm is for: 128 spp gives units of ~25 ms instead of
        # ~5 ms, so the fixed cost per unit (two calls, merge, encode) shows less.
        if not a.quick:
            fj2 = os.path.join(a.out, "farm-128.json")
            farm2 = [sys.executable, os.path.join(ROOT, "bench/farm/farm_bench.py"), "--bin",
                     os.path.join(a.build, "bin"), "--scene", os.path.join(cbox_dir, "cbox-d8.xml"),
                     "--spp", 128, "--repeat", a.repeat, "--json", fj2]
            log(run(farm2).rstrip())
            perf["farm_large"] = json.load(open(fj2))
    perf["load_before"], perf["load_after"] = load_before, os.getloadavg()
    perf["seconds"] = time.time() - t_start
    results["performance"] = perf
    # Paths relative to the repository: the JSON goes into docs/ with --docs.
    text = json.dumps(results, indent=2).replace(ROOT + os.sep, "")
    open(os.path.join(a.out, "performance.json"), "w").write(text + "\n")
    write_performance_md(a, results)
    log("wrote %s/{compare.md,compare.csv,compare.png,performance.md,performance.json} in %.0f s" %
        (a.out, time.time() - t_start))
    if a.docs:
        copy_docs(a)
    return 0


def copy_docs(a):
    if True:
        d1 = os.path.join(ROOT, "docs/convergence/mitsuba")
        d2 = os.path.join(ROOT, "docs/performance")
        os.makedirs(d1, exist_ok=True)
        os.makedirs(d2, exist_ok=True)
        for f in ("compare.md", "compare.csv", "compare.png"):
            shutil.copy(os.path.join(a.out, f), d1)
        for f in ("performance.md", "performance.json"):
            shutil.copy(os.path.join(a.out, f), d2)
        log("copied into docs/convergence/mitsuba/ and docs/performance/")


def summarize(curves, ref_self):
    """The per-curve table and the ratios of one case. Equal time T (wall) and equal CPU
    time Tc are the last times every curve reached."""
    llvm = "llvm_ad_rgb"
    tmax = min(p[-1]["seconds"] for p in curves.values())
    cmax = min(p[-1]["cpu_seconds"] for p in curves.values())
    emin = min(min(r["relmse"] for r in p) for p in curves.values())
    table = []
    for name, pts in curves.items():
        tp = [(r["seconds"], r["relmse"]) for r in pts]
        cp = [(r["cpu_seconds"], r["relmse"]) for r in pts]
        tt, extrap = time_to(tp, 1e-3)
        last = pts[-1]
        table.append(dict(curve=name, spp=last["spp"], seconds=last["seconds"],
                          cpu_seconds=last["cpu_seconds"], final=last["relmse"],
                          at_t=loglog_at(tp, tmax), at_cpu=loglog_at(cp, cmax), time_1e3=tt,
                          extrap=extrap, eff=1 / (last["relmse"] * last["seconds"]),
                          eff_cpu=1 / (last["relmse"] * last["cpu_seconds"]), slope=slope(tp),
                          samples_per_cpu=last["samples"] / last["cpu_seconds"]))
    by = {t["curve"]: t for t in table}
    pm = by.get("path_mis")
    ratios, cratios = {}, {}
    for v in (llvm, "scalar_rgb"):
        mv = by["mitsuba " + v]
        if pm and pm["at_t"] and mv["at_t"]:
            ratios[v] = pm["at_t"] / mv["at_t"]
        if pm and pm["at_cpu"] and mv["at_cpu"]:
            cratios[v] = pm["at_cpu"] / mv["at_cpu"]
    # Time for path_mis to reach the error llvm_ad_rgb ends at, against llvm's time (wall
    # and CPU).
    mv = by["mitsuba " + llvm]
    t_eq, t_eq_ex = time_to([(r["seconds"], r["relmse"]) for r in curves["path_mis"]], mv["final"])
    c_eq, c_eq_ex = time_to([(r["cpu_seconds"], r["relmse"]) for r in curves["path_mis"]], mv["final"])
    return dict(smallest_error=emin, reference_ok=ref_self < 0.01 * emin, t_equal=tmax,
                cpu_equal=cmax, table=table, equal_time_ratio=ratios, equal_cpu_ratio=cratios,
                time_to_llvm_error_ratio=t_eq / mv["seconds"],
                time_to_llvm_error_extrapolated=t_eq_ex,
                cpu_to_llvm_error_ratio=c_eq / mv["cpu_seconds"],
                cpu_to_llvm_error_extrapolated=c_eq_ex)


def curves_from_csv(path):
    out = {}
    with open(path) as f:
        for r in csv.DictReader(f):
            out.setdefault(r["case"], {}).setdefault(r["curve"], []).append(
                {k: float(r[k]) for k in ("seconds", "cpu_seconds", "spp", "samples", "relmse")})
    return out


def read_log_any(path):
    return read_log_rows(path)[-1]


def read_log_rows(path):
    with open(path) as f:
        rows = [r for r in csv.DictReader(line for line in f if not line.startswith("#"))]
    return [{"samples": int(r["samples"]), "cpu_seconds": float(r["cpu_seconds"]),
             "seconds": float(r["seconds"])} for r in rows]


def fmt(x, f="%.3g"):
    return "–" if x is None else f % x


def write_compare_md(a, results):
    L = []
    for c in results["cases"]:
        L.append("**%s** — reference: Tessera path_mis, %d spp, own noise (self-relMSE from its "
                 "halves) %.3g = %.2f%% of the smallest error reported (%.3g)%s."
                 % (c["title"], c["reference_spp"], c["reference_self_relmse"],
                    100 * c["reference_self_relmse"] / c["smallest_error"], c["smallest_error"],
                    "" if c["reference_ok"] else " — **above 1%**"))
        L.append("")
        L.append("| curve | spp | seconds | CPU-s | final relMSE | relMSE at T | relMSE at equal "
                 "CPU-s | time to 1e-3 (s) | efficiency 1/(relMSE·s) | per CPU-s | slope | "
                 "samples per CPU-s |")
        L.append("|---|---|---|---|---|---|---|---|---|---|---|---|")
        for t in c["table"]:
            tt = ("≈%.3g*" if t["extrap"] else "%.3g") % t["time_1e3"]
            L.append("| %s | %g | %.3g | %.3g | %.4g | %s | %s | %s | %.4g | %.4g | %.2f | %.3g M |" %
                     (t["curve"], t["spp"], t["seconds"], t["cpu_seconds"], t["final"],
                      fmt(t["at_t"], "%.4g"), fmt(t["at_cpu"], "%.4g"), tt, t["eff"],
                      t["eff_cpu"], t["slope"], t["samples_per_cpu"] / 1e6))
        r, rc = c["equal_time_ratio"], c["equal_cpu_ratio"]
        L.append("")
        L.append("Equal-time relMSE ratio path_mis / Mitsuba (T = %.3g s wall): **%s** against "
                 "llvm_ad_rgb, **%s** against scalar_rgb; at equal CPU time (%.3g CPU-s): %s and "
                 "%s (below 1: Tessera better)." %
                 (c["t_equal"], fmt(r.get("llvm_ad_rgb"), "%.2f"), fmt(r.get("scalar_rgb"), "%.2f"),
                  c["cpu_equal"], fmt(rc.get("llvm_ad_rgb"), "%.2f"), fmt(rc.get("scalar_rgb"), "%.2f")))
        L.append("")
    L.append("\\* not reached within the ladder: extrapolated from the last point with slope −1 "
             "(= 1/(efficiency × 1e-3)).")
    open(os.path.join(a.out, "compare.md"), "w").write("\n".join(L) + "\n")


# One colour per curve across the panels.
COLOURS = {"path_mats": "C0", "path_ems": "C1", "path_mis": "C2", "direct_mis": "C4",
           "mitsuba llvm_ad_rgb": "C3", "mitsuba scalar_rgb": "C5"}


def plot(a, results):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    cs = results["cases"]
    fig, axs = plt.subplots(2, len(cs), figsize=(5.2 * len(cs), 8.4), dpi=100)
    cv = curves_from_csv(os.path.join(a.out, "compare.csv"))
    for col, c in enumerate(cs):
        for row, (key, label, tref) in enumerate((("seconds", "wall-clock seconds (2 cores)", c["t_equal"]),
                                                   ("cpu_seconds", "CPU seconds (all threads)", c["cpu_equal"]))):
            ax = axs[row][col]
            curves = cv[c["name"]]
            for name, pts in curves.items():
                style = "--s" if name.startswith("mitsuba") else "-o"
                ax.plot([p[key] for p in pts], [p["relmse"] for p in pts], style, markersize=3,
                        linewidth=1.3, label=name, color=COLOURS.get(name))
            t0 = min(p[0][key] for p in curves.values())
            t1 = max(p[-1][key] for p in curves.values())
            pm = curves["path_mis"][0]
            e0 = pm["relmse"] * pm[key] / t0
            ax.plot([t0, t1], [e0, e0 * t0 / t1], ":", color="gray", label="slope −1")
            ax.axvline(tref, color="gray", linewidth=0.6, alpha=0.5)
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlabel(label)
            ax.set_ylabel("relMSE")
            ax.set_title(c["title"], fontsize=9)
            ax.grid(True, which="both", alpha=0.25)
            ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(os.path.join(a.out, "compare.png"))


def write_performance_md(a, results):
    p = results["performance"]
    L = ["| figure | measured (median, min–max) | goal | met |", "|---|---|---|---|"]

    def row(name, val, goal, ok):
        L.append("| %s | %s | %s | %s |" % (name, val, goal, "–" if ok is None else ("yes" if ok else "**no**")))

    def mm(s, f="%.2f"):
        return (f + " (" + f + "–" + f + ")") % (s["median"], s["min"], s["max"])

    def spc_goal(key):
        # The heavy scene is bound by traversal more than by shading: a lower bar.
        return 1.1 if key.startswith("heavy") else 1.3

    for k, v in p["samples_per_cpu_second"].items():
        row("path_mis / llvm_ad_rgb samples per CPU-s, %s (%.3g M vs %.3g M)" %
            (k, v["path_mis"]["median"] / 1e6, v["llvm_ad_rgb"]["median"] / 1e6),
            mm(v["ratio"]), "≥ %.1f" % spc_goal(k), v["ratio"]["median"] >= spc_goal(k))
    for c in results["cases"]:
        if c["name"] == "direct":
            continue
        for what, key in (("wall", "time"), ("CPU", "cpu")):
            v, ex = c[key + "_to_llvm_error_ratio"], c[key + "_to_llvm_error_extrapolated"]
            row("path_mis %s time to llvm_ad_rgb's final relMSE / llvm's, %s depth 8" % (what, c["name"]),
                "%.2f%s" % (v, " (extrapolated)" if ex else ""), "≤ 0.67", v <= 0.67)
    for k, e in p["embree"].items():
        r = e["raw_rays_per_second"]
        i = e["integrator"]
        row("integrator rays/s / raw Embree same mix, each kind of ray against the raw call used for it, %s (%.3g M rays/s; "
            "%.2f + %.2f rays per sample)" % (k, i["rays_per_second"]["median"] / 1e6,
                                             i["intersect_rays"] / i["samples"], i["occluded_rays"] / i["samples"]),
            mm(i["ratio_to_raw"]), "≥ 0.85", i["ratio_to_raw"]["median"] >= 0.85)
        if i.get("path_state_bytes_per_thread"):
            row("wavefront path state per render thread, %s (KiB)" % k,
                "%.0f" % (i["path_state_bytes_per_thread"] / 1024), "bounded", None)
        for kind in ("intersect1_incoherent", "intersect16_incoherent", "intersect16_camera_coherent",
                     "occluded1_incoherent", "occluded16_incoherent", "occluded16_camera_shadow_coherent"):
            row("raw Embree %s, %s (M rays/s, 2 threads)" % (kind, k), mm({x: r[kind][x] / 1e6 for x in ("median", "min", "max")}, "%.1f"), "", None)
        row("scene load (parse + OBJ + BVH) / raw Embree build (robust, high), %s (%.3f s vs %.3f s; "
            "Embree defaults %.3f s)" % (k, e["load_seconds"]["median"], e["raw_build_seconds_tessera_flags"]["median"],
                                         e["raw_build_seconds_default"]["median"]),
            "%.2f" % (e["load_seconds"]["median"] / e["raw_build_seconds_tessera_flags"]["median"]), "", None)
        row("Tessera Accel build / raw Embree build, same flags, %s" % k,
            "%.2f" % (e["accel_build_seconds"]["median"] / e["raw_build_seconds_tessera_flags"]["median"]), "", None)
        tb = e["tile_bytes"]
        row("bytes per %dx%d tile and pass of %d spp (EXR result), %s" % (tb["tile_size"], tb["tile_size"], tb["pass_spp"], k),
            "%.0f" % tb["mean_bytes"], "", None)
    if "farm" in p:
        f = p["farm"]
        o = f["overhead"]["farm_over_local"][0]
        row("farm, 1 worker (2 threads) / local render time, cbox %d spp" % f["spp"], mm(o, "%.3f"), "≤ 1.05", o["median"] <= 1.05)
        s = f["scaling"]["speedup"][0]
        row("2 single-thread workers / 1, speed-up, cbox %d spp" % f["spp"], mm(s), "≥ 1.8", s["median"] >= 1.8)
        if "farm_large" in p:
            g = p["farm_large"]
            o2 = g["overhead"]["farm_over_local"][0]
            row("farm, 1 worker (2 threads) / local render time, cbox %d spp (%.3f s per unit)"
                % (g["spp"], g["overhead"]["unit_seconds_one_worker"]), mm(o2, "%.3f"), "≤ 1.05",
                o2["median"] <= 1.05)
            s2 = g["scaling"]["speedup"][0]
            row("2 single-thread workers / 1, speed-up, cbox %d spp" % g["spp"], mm(s2), "≥ 1.8",
                s2["median"] >= 1.8)
        unit = f["overhead"]["unit_seconds_one_worker"]
        mt = p["merge_tiles_per_second"]
        frac = 64 / unit / mt["median"]
        row("merge cost with 64 workers: (64 × units/s of one worker) / merge rate (%.0f tiles/s over "
            "gRPC; one worker %.4f s per unit)" % (mt["median"], unit), "%.3f" % frac, "≤ 0.02", frac <= 0.02)
        if "memory" in f:
            small, big = f["memory"]["small"], f["memory"]["heavy"]
            mesh = p["embree"]["heavy"]["mesh_bytes"]
            fixed = small["worker_vmhwm_bytes"]
            ratio = (big["worker_vmhwm_bytes"] - fixed) / mesh
            bvh = p["embree"]["heavy"].get("raw_bvh_resident_bytes")
            row("worker peak RSS for the heavy scene: (RSS − RSS with cbox) / mesh data (%.0f MiB − "
                "%.0f MiB fixed) / %.0f MiB%s" % (big["worker_vmhwm_bytes"] / 2**20, fixed / 2**20, mesh / 2**20,
                                                 "; a raw Embree BVH of it alone: %.0f MiB" % (bvh / 2**20) if bvh else ""),
                "%.2f" % ratio, "≤ 2", ratio <= 2)
            # Side by side with Mitsuba 3's peak RSS for the same scenes (its largest over the
            # samples-per-CPU-second renders).
            mrss = {}
            for v in p["samples_per_cpu_second"].values():
                if v.get("mitsuba_peak_rss_bytes"):
                    mrss[v["scene"]] = max(mrss.get(v["scene"], 0), v["mitsuba_peak_rss_bytes"])
            for name, w in (("cbox", small), ("heavy", big)):
                if name in mrss:
                    r = w["worker_vmhwm_bytes"] / mrss[name]
                    row("worker peak RSS / Mitsuba 3 llvm_ad_rgb peak RSS, %s (%.0f MiB vs %.0f MiB)"
                        % (name, w["worker_vmhwm_bytes"] / 2**20, mrss[name] / 2**20), "%.2f" % r,
                        "≤ 1.0" if name == "heavy" else "", (r <= 1.0) if name == "heavy" else None)
            comp = f["memory"].get("heavy_compact")
            if comp:
                rc = (comp["worker_vmhwm_bytes"] - fixed) / mesh
                row("the same with tessera-worker --compact-bvh (%.0f MiB; tracing ~15-20%% slower)"
                    % (comp["worker_vmhwm_bytes"] / 2**20), "%.2f" % rc, "≤ 2", rc <= 2)
    L.append("")
    L.append("Load average before %.1f, after %.1f (2 cores, shared with other builds); run took %.0f s."
             % (p["load_before"][0], p["load_after"][0], p["seconds"]))
    open(os.path.join(a.out, "performance.md"), "w").write("\n".join(L) + "\n")


if __name__ == "__main__":
    sys.exit(main())
