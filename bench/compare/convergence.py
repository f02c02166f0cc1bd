"""Part A: relMSE against seconds. For each case, Tessera's integrators and Mitsuba 3
`llvm_ad_rgb` and `scalar_rgb` at an spp ladder (one standalone render per step and
renderer, scene loading outside the clock), all against ONE reference per case: a high-spp
Tessera path_mis render (sobol sampler) whose own noise (from its halves) must be below 1% of the smallest
error reported. The samplers: the case's `sobol` integrators once more with Tessera's sobol
sampler (curve "INTEGRATOR sobol"), and llvm_ad_rgb once more with each of Mitsuba's stock
samplers (curve "mitsuba llvm_ad_rgb SAMPLER"; the scenes' own is independent)."""
import os
import sys
import time

import curves
import renderers
import scenes
from shell import digest, log

# Mitsuba 3's stock samplers beside its independent one (the translated scenes' sampler).
MITSUBA_SAMPLERS = ("ldsampler", "multijitter", "orthogonal")


def ladder(quick):
    """Standalone renders at 1, 2, 4, ... top spp, and the reference's spp: its own noise is
    about top/ref_spp of the error at `top`, so below 1% needs ref_spp > 100 top."""
    top = 4 if quick else 16
    return [s for s in (1, 2, 4, 8, 16, 32, 64) if s <= top], (256 if quick else 2560)


# The references' sampler: the QMC curves of the diffuse box go below what an independent
# reference of the same spp resolves. Its passes (ref_spp / 8) are whole replicates, so the
# halves are independent and their difference measures its noise.
REF_SAMPLER = "sobol"


def reference(a, case, tscene, ref_spp):
    """The case's reference, cached by scene content, spp, sampler and the renderer's source
    tree: a rebuild of the same renderer keeps it, a change of the renderer renders it again."""
    mdir = os.path.join(case["dir"], "meshes")
    meshes = sorted(os.path.join(mdir, f) for f in os.listdir(mdir))
    key = digest([tscene] + meshes + [a.renderer_key, REF_SAMPLER]) + "-%d" % ref_spp
    ref = os.path.join(a.out, "ref-%s-%s.exr" % (case["name"], key))
    if a.new_reference or not os.path.exists(ref.replace(".exr", ".half1.exr")):
        log("%s: reference, path_mis %s %d spp ..." % (case["name"], REF_SAMPLER, ref_spp))
        t0 = time.time()
        renderers.tessera_render(a.tessera, tscene, ref, ref_spp, ref_spp // 8, 1000003,
                                 halves=True, sampler=REF_SAMPLER)
        log("  %.0f s" % (time.time() - t0))
    return ref


def run_case(a, case, res):
    """The curves of one case and its summary (curves.summarize plus the reference)."""
    steps, ref_spp = ladder(a.quick)
    ref_spp *= case.get("ref_factor", 1)
    base = os.path.join(case["dir"], "%s-d%s" % (case["name"], case["depth"]))
    tscene, mscene = base + ".xml", base + ".mitsuba.xml"
    scenes.variant(case["src"], tscene, case["depth"], resolution=res if a.quick else None)
    scenes.mitsuba_scene(a.py, tscene, mscene, case["depth"])
    ref = reference(a, case, tscene, ref_spp)
    ref_self = renderers.self_relmse(a.tessera, ref)
    cv = {}
    for integ in case["tessera"]:
        out = os.path.join(a.out, "%s-%s.exr" % (case["name"], integ))
        iscene = "%s-%s.xml" % (base, integ)
        scenes.variant(tscene, iscene, None if integ.startswith("direct") else case["depth"], integ)
        # One pass per ladder step, like the Mitsuba side: a render in passes of 1 spp would
        # pay a pass barrier per point.
        for sampler in [None] + (["sobol"] if integ in case.get("sobol", ()) else []):
            name = integ + (" " + sampler if sampler else "")
            out = os.path.join(a.out, "%s-%s.exr" % (case["name"], name.replace(" ", "-")))
            cv[name] = [row for i, spp in enumerate(steps)
                        for row in renderers.tessera_render(a.tessera, iscene, out, spp, spp,
                                                            7 + 1000 * i, reference=ref,
                                                            sampler=sampler)]
    runs = [(v, None) for v in (curves.LLVM, "scalar_rgb")]
    runs += [(curves.LLVM, s) for s in MITSUBA_SAMPLERS]
    for v, sampler in runs:
        name = v + (" " + sampler if sampler else "")
        save = os.path.join(a.out, "%s-%s.exr" % (case["name"], name.replace(" ", "-")))
        m = renderers.mitsuba(a.py, mscene, v, env=a.env, ladder=",".join(map(str, steps)),
                              reference=ref, warm=(v == curves.LLVM), save=save, sampler=sampler)
        cv["mitsuba " + name] = m["ladder"]
        # Mitsuba's numpy metric against `tessera diff` on the last image: the same number.
        d = renderers.relmse(a.tessera, save, ref)
        if abs(d - m["ladder"][-1]["relmse"]) > 1e-3 * d + 1e-9:
            sys.exit("compare: relMSE of %s disagrees with tessera diff: %g vs %g" %
                     (save, m["ladder"][-1]["relmse"], d))
    summary = dict(name=case["name"], title=case["title"], depth=case["depth"],
                   reference_spp=ref_spp, reference_sampler=REF_SAMPLER,
                   reference_self_relmse=ref_self)
    summary.update(curves.summarize(cv, ref_self))
    return cv, summary


def report(s):
    log("%s: reference self-relMSE %.3g (%.2f%% of the smallest error %.3g)%s" %
        (s["name"], s["reference_self_relmse"], 100 * s["reference_self_relmse"] / s["smallest_error"],
         s["smallest_error"], "" if s["reference_ok"] else "  ** above 1%: raise ref_spp **"))
    for t in s["table"]:
        log("  %-22s relMSE %.4g at %.3g s, %.4g at %.3g s, efficiency %.4g, slope %.2f" %
            (t["curve"], t["final"], t["seconds"], t["at_t"] or float("nan"), s["t_equal"],
             t["eff"], t["slope"]))


def run_all(a, cases, res):
    """Every case: writes OUT/compare.csv; returns the case summaries."""
    by_case, summaries = {}, []
    for c in cases:
        by_case[c["name"]], s = run_case(a, c, res)
        report(s)
        summaries.append(s)
    curves.write_csv(os.path.join(a.out, "compare.csv"), by_case)
    return summaries
