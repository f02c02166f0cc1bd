#!/usr/bin/env python3
"""Tessera against Mitsuba 3 and against Embree, in one run on one machine.

Run through bench/compare.sh (it builds release, installs libllvm19 and the venv); usage:
  run.py --build BUILD [--out OUT] [--quick] [--docs] [--skip-farm] [--new-reference]
         [--repeat N] [--from-json] [--part-a [--cases NAME,...]]

A. relMSE against seconds (convergence.py): Tessera's integrators and Mitsuba 3 on three
   cases, against one Tessera reference per case. Writes OUT/compare.{csv,md,png}.
B. Ratios (ratios.py): samples per CPU-second against llvm_ad_rgb, time to equal relMSE,
   raw Embree, farm overhead and scaling, merge throughput, bytes per tile, worker memory.
   Writes OUT/performance.{md,json}.
C. The profile (instr_profile.py): path_mis's instructions per camera sample by stage under
   callgrind, on both scenes, wavefront and scalar core; a table under part B's.
--docs writes docs/performance.md and copies the raw figures and the plot into docs/
(performance/, convergence/mitsuba/);
--from-json only rewrites tables and plot from OUT/performance.json and OUT/compare.csv.
--part-a runs part A only (OUT/compare.{csv,md,png} and OUT/cases.json), optionally for some
cases (cbox, heavy, direct): a shorter run for work on one renderer or sampler.
"""
import argparse
import json
import os
import shutil
import sys
import time

import convergence
import curves
import plot
import instr_profile
import ratios
import scenes
import tables
from shell import ROOT, log


def args():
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
    ap.add_argument("--farm-only", action="store_true",
                    help="rerun only the farm's figures (overhead, scaling, memory, fleet, soak) "
                    "into OUT/performance.json (else docs/performance/performance.json) and "
                    "rewrite the tables")
    ap.add_argument("--profile-only", action="store_true",
                    help="rerun only the instruction profile into OUT/performance.json (else "
                    "docs/performance/performance.json) and rewrite the tables")
    ap.add_argument("--part-a", action="store_true", help="only part A (error against time)")
    ap.add_argument("--cases", help="with --part-a: the cases to run, comma-separated")
    a = ap.parse_args()
    if a.cases and not a.part_a:
        ap.error("--cases needs --part-a (part B needs every case)")
    a.out = a.out or os.path.join(a.build, "bench-compare" + ("-quick" if a.quick else ""))
    a.bin = os.path.join(a.build, "bin")
    a.tessera = os.path.join(a.bin, "tessera")
    a.py = sys.executable
    a.renderer_key = scenes.renderer_key(a.tessera)
    a.env = dict(os.environ)
    return a


def write(a, results):
    tables.write_compare_md(a.out, results)
    plot.plot(a.out, results)
    tables.write_performance_md(a.out, results)
    tables.write_performance_doc(a.out, results)
    if a.docs:
        tables.copy_docs(a.out)


def last_results(a):
    """The results of the last whole run, with its error curves, for a part rerun alone."""
    src = os.path.join(a.out, "performance.json")
    if not os.path.exists(src):
        src = os.path.join(ROOT, "docs/performance/performance.json")
    results = json.load(open(src))
    if results.get("quick") != a.quick:
        sys.exit("compare: %s is of a %s run" % (src, "--quick" if results.get("quick") else "whole"))
    for f in ("compare.csv", "compare.md", "compare.png"):
        if not os.path.exists(os.path.join(a.out, f)):
            shutil.copy(os.path.join(ROOT, "docs/convergence/mitsuba", f), a.out)
    cv = curves.read_csv(os.path.join(a.out, "compare.csv"))
    for c in results["cases"]:
        c.update(curves.summarize(cv[c["name"]], c["reference_self_relmse"]))
    return results


def save(a, results):
    text = json.dumps(results, indent=2).replace(ROOT + os.sep, "")
    open(os.path.join(a.out, "performance.json"), "w").write(text + "\n")
    write(a, results)


def farm_only(a, cbox_dir, heavy_dir, t_start, load_before):
    """The farm's rows measured again, the other rows kept from the last whole run."""
    results = last_results(a)
    perf = results["performance"]
    ratios.farm_parts(a, cbox_dir, heavy_dir, perf, results["resolution"])
    perf["farm_run"] = {"date": time.strftime("%Y-%m-%d"), "load_before": load_before,
                        "load_after": os.getloadavg(), "seconds": time.time() - t_start}
    save(a, results)
    log("rewrote %s/performance.md with new farm figures in %.0f s" % (a.out, time.time() - t_start))
    return 0


def profile_only(a, cbox_dir, heavy_dir, t_start):
    """The instruction profile measured again (instruction counts do not move with the load),
    the other rows kept from the last whole run."""
    results = last_results(a)
    # The depth-8 variants the profile renders, as part B writes them.
    for c in scenes.cases(cbox_dir, heavy_dir)[:2]:
        scenes.variant(c["src"], os.path.join(c["dir"], "%s-d8.xml" % c["name"]), 8, "path_mis",
                       resolution=results["resolution"] if a.quick else None)
    prof = instr_profile.run_all(a, cbox_dir, heavy_dir)
    if prof is None:
        sys.exit("compare: --profile-only needs valgrind")
    prof["date"] = time.strftime("%Y-%m-%d")
    results["performance"]["profile"] = prof
    save(a, results)
    log("rewrote %s/performance.md with a new profile in %.0f s" % (a.out, time.time() - t_start))
    return 0


def main():
    a = args()
    os.makedirs(a.out, exist_ok=True)
    if a.from_json:
        results = json.load(open(os.path.join(a.out, "performance.json")))
        cv = curves.read_csv(os.path.join(a.out, "compare.csv"))
        for c in results["cases"]:
            c.update(curves.summarize(cv[c["name"]], c["reference_self_relmse"]))
        write(a, results)
        return 0
    t_start, load_before = time.time(), os.getloadavg()
    cbox_dir, heavy_dir = scenes.prepare(a.out, a.quick)
    if a.farm_only:
        return farm_only(a, cbox_dir, heavy_dir, t_start, load_before)
    if a.profile_only:
        return profile_only(a, cbox_dir, heavy_dir, t_start)
    cases = scenes.cases(cbox_dir, heavy_dir)
    res = 64 if a.quick else 256
    results = {"quick": a.quick, "resolution": res, "date": time.strftime("%Y-%m-%d")}
    if a.cases:
        names = a.cases.split(",")
        unknown = set(names) - {c["name"] for c in cases}
        if unknown:
            sys.exit("compare: no such case: %s" % ", ".join(sorted(unknown)))
        cases = [c for c in cases if c["name"] in names]
    results["cases"] = convergence.run_all(a, cases, res)
    if a.part_a:
        text = json.dumps(results, indent=2).replace(ROOT + os.sep, "")
        open(os.path.join(a.out, "cases.json"), "w").write(text + "\n")
        tables.write_compare_md(a.out, results)
        plot.plot(a.out, results)
        log("wrote %s/{compare.md,compare.csv,compare.png,cases.json} in %.0f s"
            % (a.out, time.time() - t_start))
        return 0
    perf = ratios.run_all(a, cases, results["cases"], res, cbox_dir, heavy_dir)
    perf["profile"] = instr_profile.run_all(a, cbox_dir, heavy_dir)
    perf["load_before"], perf["load_after"] = load_before, os.getloadavg()
    perf["seconds"] = time.time() - t_start
    results["performance"] = perf
    # Paths relative to the repository: the JSON goes into docs/ with --docs.
    text = json.dumps(results, indent=2).replace(ROOT + os.sep, "")
    open(os.path.join(a.out, "performance.json"), "w").write(text + "\n")
    write(a, results)
    log("wrote %s/{compare.md,compare.csv,compare.png,performance.md,performance.json} in %.0f s"
        % (a.out, time.time() - t_start))
    return 0


if __name__ == "__main__":
    sys.exit(main())
