"""The generated tables: compare.md (part A) and performance.md (part B), and their copies
in docs/ (--docs)."""
import os
import shutil

from shell import HERE, ROOT, log


def fmt(x, f="%.3g"):
    return "–" if x is None else f % x


def write_compare_md(out, results):
    """OUT/compare.md: per case, the curve table and the equal-time ratios."""
    L = []
    for c in results["cases"]:
        L.append("**%s** — reference: Tessera path_mis, %s, %d spp, own noise (self-relMSE from its "
                 "halves) %.3g = %.2f%% of the smallest error reported (%.3g)%s."
                 % (c["title"], c.get("reference_sampler", "independent"), c["reference_spp"],
                    c["reference_self_relmse"],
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
        L += sampler_lines(c)
    L.append("\\* not reached within the ladder: extrapolated from the last point with slope −1 "
             "(= 1/(efficiency × 1e-3)).")
    open(os.path.join(out, "compare.md"), "w").write("\n".join(L) + "\n")


def sampler_lines(c):
    """compare.md's sampler paragraph of one case: llvm_ad_rgb's samplers at T, and path_mis
    with either Tessera sampler against each."""
    sm = c.get("samplers")
    if not sm or not sm["pairs"]:
        return []
    L = ["Samplers: llvm_ad_rgb's relMSE at T with " +
         ", ".join("%s %s" % (m, fmt(e, "%.4g")) for m, e in sm["relmse_at_t"].items()) +
         "; best at equal time: **%s**." % sm["best"], "",
         "| Tessera | against llvm_ad_rgb with | relMSE ratio at T | wall time to its final "
         "relMSE / its time |", "|---|---|---|---|"]
    for p in sm["pairs"]:
        L.append("| %s | %s | %s | %s |" % (p["tessera"], p["mitsuba"], fmt(p["at_t_ratio"], "%.2f"),
                                            ("≈%.2f*" if p["extrapolated"] else "%.2f") % p["time_ratio"]))
    L.append("")
    return L


def sampler_rows(row, c):
    """performance.md's rows of one case for the samplers: which of Mitsuba's is best at equal
    time, and path_mis with Tessera's independent and sobol against llvm_ad_rgb with
    independent and with that best one (wall time to its final relMSE / its time)."""
    sm = c.get("samplers")
    if not sm or not sm["pairs"]:
        return
    if len(sm["relmse_at_t"]) > 1:
        row("best llvm_ad_rgb sampler at equal time, %s (relMSE at %.3g s: %s)" %
            (c["name"], c["t_equal"], ", ".join("%s %s" % (m, fmt(e)) for m, e in sm["relmse_at_t"].items())),
            sm["best"] or "–", "", None)
    pairs = {(p["tessera"], p["mitsuba"]): p for p in sm["pairs"]}
    for m in dict.fromkeys(("independent", sm["best"])):
        ps = [(t, pairs.get(("path_mis" + t, m))) for t in ("", " sobol")]
        if any(p is None for _, p in ps):
            continue
        row("path_mis (Tessera's independent, sobol): wall time to the final relMSE of llvm_ad_rgb "
            "with %s / its time, %s" % (m, c["name"]),
            ", ".join("%s %.2f%s" % (t.strip() or "independent", p["time_ratio"],
                                     " (extrapolated)" if p["extrapolated"] else "") for t, p in ps),
            "", None)


def write_performance_md(out, results):
    """OUT/performance.md: one row per figure with its goal."""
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
        # The Tessera figure is kept under "path_mis" whichever integrator made it.
        ti, mi = v.get("tessera_integrator", "path_mis"), v.get("mitsuba_integrator", "path")
        what = "%s / llvm_ad_rgb%s" % (ti, "" if mi == "path" else " " + mi)
        row("%s samples per CPU-s, %s (%.3g M vs %.3g M)" %
            (what, k, v["path_mis"]["median"] / 1e6, v["llvm_ad_rgb"]["median"] / 1e6),
            mm(v["ratio"]), "≥ %.1f" % spc_goal(k), v["ratio"]["median"] >= spc_goal(k))
    for c in results["cases"]:
        if c["name"] == "direct":
            continue
        for what, key in (("wall", "time"), ("CPU", "cpu")):
            v, ex = c[key + "_to_llvm_error_ratio"], c[key + "_to_llvm_error_extrapolated"]
            row("path_mis %s time to llvm_ad_rgb's final relMSE / llvm's, %s depth 8" % (what, c["name"]),
                "%.2f%s" % (v, " (extrapolated)" if ex else ""), "≤ 0.67", v <= 0.67)
    for c in results["cases"]:
        sampler_rows(row, c)
    for k, e in p["embree"].items():
        r = e["raw_rays_per_second"]
        i = e["integrator"]
        row("integrator rays/s / raw Embree same mix, each kind of ray against the raw call used for it, %s (%.3g M rays/s; "
            "%.2f + %.2f rays per sample)" % (k, i["rays_per_second"]["median"] / 1e6,
                                             i["intersect_rays"] / i["samples"], i["occluded_rays"] / i["samples"]),
            mm(i["ratio_to_raw"]), "≥ 0.85", i["ratio_to_raw"]["median"] >= 0.85)
        if "stream_cpu_seconds_per_sample" in i:
            ns = i["stream_cpu_seconds_per_sample"]["median"] * 1e9
            row("CPU per sample inside Accel's stream calls (Embree and the packets' copies), %s: ns "
                "(share of the render's CPU)" % k,
                "%.0f (%.0f%%)" % (ns, 100 * i["stream_share_of_render"]), "", None)
            spc = p["samples_per_cpu_second"].get("%s depth 8" % k)
            if spc:
                # Two ratios, each measured within its own part of the run: the absolute
                # rates of the two parts move with the machine's speed between them.
                bound = spc["ratio"]["median"] / i["stream_share_of_render"]
                row("path_mis / llvm_ad_rgb samples per CPU-s were the stream calls all a sample cost, "
                    "%s depth 8: the samples-per-CPU-s row over the stream calls' share "
                    "(a bound on that row)" % k, "%.2f" % bound, "", None)
        nr = e.get("raw_rays_per_second_not_robust")
        if nr:
            row("raw Embree without / with robust traversal (Mitsuba 3's scene flags / Tessera's), "
                "%s: intersect16_incoherent, occluded16_incoherent" % k,
                "%.2f, %.2f" % tuple(nr[x]["median"] / r[x]["median"]
                                     for x in ("intersect16_incoherent", "occluded16_incoherent")), "", None)
            row("raw Embree CPU per sample for the integrator's rays, with / without robust traversal, %s (ns)" % k,
                "%.0f / %.0f" % (i["raw_cpu_seconds_per_sample"] * 1e9,
                                 i["raw_cpu_seconds_per_sample_not_robust"] * 1e9), "", None)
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
            "gRPC; one worker %.4f s per unit)" % (mt["median"], unit), "%.3f" % frac, "", None)
        if "memory" in f:
            small, big = f["memory"]["small"], f["memory"]["heavy"]
            mesh = p["embree"]["heavy"]["mesh_bytes"]
            fixed = small["worker_vmhwm_bytes"]
            ratio = (big["worker_vmhwm_bytes"] - fixed) / mesh
            bvh = p["embree"]["heavy"].get("raw_bvh_resident_bytes")
            row("worker peak RSS for the heavy scene: (RSS − RSS with cbox) / mesh data (%.0f MiB − "
                "%.0f MiB fixed) / %.0f MiB%s" % (big["worker_vmhwm_bytes"] / 2**20, fixed / 2**20, mesh / 2**20,
                                                 "; a raw Embree BVH of it alone: %.0f MiB" % (bvh / 2**20) if bvh else ""),
                "%.2f" % ratio, "", None)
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
                row("the same with tessera-worker --compact-bvh (%.0f MiB)"
                    % (comp["worker_vmhwm_bytes"] / 2**20), "%.2f" % rc, "", None)
    for n, fl in sorted(p.get("fleet", {}).items(),
                        key=lambda kv: (int(kv[0].split("-")[0]), kv[0])):
        # What one coordinator must hold: 1,000 and 3,000 workers at 3-s units, the coordinator
        # on a CPU of its own.
        shared = n.endswith("-shared")
        n = n.split("-")[0]
        goal = n in ("1000", "3000") and not shared
        where = ("sharing the CPUs with the fleet" if shared or not fl.get("pinned")
                 else "on a CPU of its own")
        runs = fl.get("coordinator_cpu_cores_runs", [])
        spread = ("; median of %d runs, %.3f-%.3f" % (len(runs), min(runs), max(runs))
                  if len(runs) > 1 else "")
        row("fleet of %s simulated workers, 3-s units: coordinator CPU cores, %s (RSS %.0f MiB, "
            "%d units, %.0f calls/s%s)" % (n, where, fl["coordinator_rss_mib"], fl["units_done"],
                                           fl.get("calls_per_second", 0), spread),
            "%.3f" % fl["coordinator_cpu_cores"],
            "≤ 0.5" if goal else "", (fl["coordinator_cpu_cores"] <= 0.5) if goal else None)
        if shared:
            continue
        row("fleet of %s: LeaseWork p99 (p50 %.1f ms; the other units come with a result's "
            "reply) (ms)" % (n, fl["lease_p50_ms"]),
            "%.1f" % fl["lease_p99_ms"], "≤ 50" if goal else "", (fl["lease_p99_ms"] <= 50) if goal else None)
        row("fleet of %s: complete p99 (p50 %.1f ms) (ms)" % (n, fl["complete_p50_ms"]),
            "%.1f" % fl["complete_p99_ms"], "≤ 100" if goal else "",
            (fl["complete_p99_ms"] <= 100) if goal else None)
        row("fleet of %s: units lost (leased, neither merged nor requeued)" % n, "%d" % fl["units_lost"],
            "0", fl["units_lost"] == 0)
    if "farm_guide" in p:
        fg = p["farm_guide"]
        g, m = fg["path_guided"], fg["path_mis"]
        for it in g["iterations"]:
            row("path_guided on the farm (%s, %s, %d spp, 2 workers): training iteration %d, "
                "guide blob / its units' statistics (bytes; learnt %.2f s into the job)"
                % (fg["scene"], fg["resolution"], fg["spp"], it["iteration"], it["learnt_at_seconds"]),
                "%d / %d" % (it["guide_bytes"], it["statistics_bytes"]), "", None)
        row("path_guided on the farm: training CPU seconds, of the job's %.1f s (path_mis %.1f s)"
            % (g["render_seconds"], m["render_seconds"]), "%.2f" % g["training_cpu_seconds"], "", None)
        row("path_guided on the farm: worker peak RSS, path_guided / path_mis (MiB)",
            "%.0f / %.0f" % (max(g["worker_peak_mib"]), max(m["worker_peak_mib"])), "", None)
    if "soak" in p:
        sk = p["soak"]
        rss = [x["coordinator_rss_mib"] for x in sk["samples"]]
        st = [x["state_mib"] for x in sk["samples"]]
        row("soak, %d small jobs (%d kept): coordinator RSS, later peak minus earlier once jobs end (MiB; %.0f–%.0f MiB)"
            % (sk["jobs_done"], sk["retain_jobs"], min(rss[1:] or rss), max(rss)), "%+.1f" % sk["rss_growth_mib"],
            "flat", sk["rss_flat"])
        row("soak: state folder, later peak minus earlier (MiB; %.1f–%.1f MiB)" % (min(st[1:] or st), max(st)),
            "%+.1f" % sk["state_growth_mib"], "flat", sk["state_flat"])
    L.append("")
    L.append("Load average before %.1f, after %.1f (2 cores, shared with other builds); run took %.0f s."
             % (p["load_before"][0], p["load_after"][0], p["seconds"]))
    if p.get("farm_run"):
        fr = p["farm_run"]
        L.append("")
        L.append("The farm's rows (merge, farm, memory, fleet, soak, path_guided on the farm) are of a later run (`bench/compare.sh --farm-only`, "
                 "%s): load average before %.1f, after %.1f; it took %.0f s."
                 % (fr["date"], fr["load_before"][0], fr["load_after"][0], fr["seconds"]))
    if p.get("profile"):
        L += profile_table(p["profile"])
    open(os.path.join(out, "performance.md"), "w").write("\n".join(L) + "\n")


def profile_table(prof):
    """Instructions per camera sample by stage (profile.py), both scenes, both cores."""
    cols = [(s, c) for s in ("cbox", "heavy") for c in ("wavefront", "scalar") if c in prof["scenes"].get(s, {})]
    L = ["", "### Where a sample's instructions go", "",
         "path_mis, depth 8, %dx%d at %d spp, one thread, under callgrind: instructions per camera "
         "sample by stage (bench/profile/instructions.py)%s." % (
             prof["size"], prof["size"], prof["spp"],
             ", of a later run (`bench/compare.sh --profile-only`, %s)" % prof["date"]
             if prof.get("date") else ""), "",
         "| stage | " + " | ".join("%s, %s core" % sc for sc in cols) + " |",
         "|---|" + "---|" * len(cols)]
    stages = {}
    for s, c in cols:
        for k, v in prof["scenes"][s][c]["stages"].items():
            stages[k] = max(stages.get(k, 0), v)
    for k in sorted(stages, key=lambda k: -stages[k]):
        L.append("| %s | " % k + " | ".join("%.0f" % prof["scenes"][s][c]["stages"].get(k, 0) for s, c in cols) + " |")
    L.append("| **total** | " + " | ".join("**%.0f**" % prof["scenes"][s][c]["instructions_per_sample"] for s, c in cols) + " |")
    emb = "Embree traversal"
    L.append("| outside Embree, per Embree instruction | " + " | ".join(
        "%.2f" % ((prof["scenes"][s][c]["instructions_per_sample"] - prof["scenes"][s][c]["stages"].get(emb, 0))
                  / max(prof["scenes"][s][c]["stages"].get(emb, 0), 1)) for s, c in cols) + " |")
    return L


def write_performance_doc(out, results):
    """OUT/performance-doc.md, docs/performance.md with --docs: how each ratio is measured
    (performance_intro.md) and the table of this run."""
    when = (" of %s" % results["date"]) if results.get("date") else ""
    intro = open(os.path.join(HERE, "performance_intro.md")).read()
    table = open(os.path.join(out, "performance.md")).read()
    text = "%s\n## The table\n\nThe last run%s%s:\n\n%s" % (
        intro, when, " (--quick)" if results.get("quick") else "", table)
    open(os.path.join(out, "performance-doc.md"), "w").write(text)


def copy_docs(out):
    d1 = os.path.join(ROOT, "docs/convergence/mitsuba")
    d2 = os.path.join(ROOT, "docs/performance")
    os.makedirs(d1, exist_ok=True)
    os.makedirs(d2, exist_ok=True)
    for f in ("compare.md", "compare.csv", "compare.png"):
        shutil.copy(os.path.join(out, f), d1)
    shutil.copy(os.path.join(out, "performance.json"), d2)
    shutil.copy(os.path.join(out, "performance-doc.md"), os.path.join(ROOT, "docs/performance.md"))
    log("copied into docs/performance.md, docs/performance/ and docs/convergence/mitsuba/")
