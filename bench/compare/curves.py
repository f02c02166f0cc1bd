"""Error curves (relMSE against seconds) and what is read off them: error at equal time,
time to an error, slope, and the per-case summary of part A."""
import csv
import math

LLVM = "llvm_ad_rgb"
FIELDS = ("seconds", "cpu_seconds", "spp", "samples", "relmse")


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
    """Least-squares slope in log-log, without the first point when there are three or more."""
    p = pts[1:] if len(pts) >= 3 else pts
    xs = [math.log(t) for t, _ in p]
    ys = [math.log(e) for _, e in p]
    mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
    sxx = sum((x - mx) ** 2 for x in xs)
    return sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sxx if sxx > 0 else float("nan")


def along(pts, key):
    return [(r[key], r["relmse"]) for r in pts]


def summarize(curves, ref_self):
    """The per-curve table and the ratios of one case. Equal time T (wall) and equal CPU
    time Tc are the last times every curve reached."""
    tmax = min(p[-1]["seconds"] for p in curves.values())
    cmax = min(p[-1]["cpu_seconds"] for p in curves.values())
    emin = min(min(r["relmse"] for r in p) for p in curves.values())
    table = []
    for name, pts in curves.items():
        tp, cp = along(pts, "seconds"), along(pts, "cpu_seconds")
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
    for v in (LLVM, "scalar_rgb"):
        mv = by["mitsuba " + v]
        if pm and pm["at_t"] and mv["at_t"]:
            ratios[v] = pm["at_t"] / mv["at_t"]
        if pm and pm["at_cpu"] and mv["at_cpu"]:
            cratios[v] = pm["at_cpu"] / mv["at_cpu"]
    # Time for path_mis to reach the error llvm_ad_rgb ends at, against llvm's time (wall
    # and CPU).
    mv = by["mitsuba " + LLVM]
    t_eq, t_eq_ex = time_to(along(curves["path_mis"], "seconds"), mv["final"])
    c_eq, c_eq_ex = time_to(along(curves["path_mis"], "cpu_seconds"), mv["final"])
    return dict(smallest_error=emin, reference_ok=ref_self < 0.01 * emin, t_equal=tmax,
                cpu_equal=cmax, table=table, equal_time_ratio=ratios, equal_cpu_ratio=cratios,
                time_to_llvm_error_ratio=t_eq / mv["seconds"],
                time_to_llvm_error_extrapolated=t_eq_ex,
                cpu_to_llvm_error_ratio=c_eq / mv["cpu_seconds"],
                cpu_to_llvm_error_extrapolated=c_eq_ex, samplers=samplers(curves, by))


# The Tessera curves set against every llvm_ad_rgb sampler.
SAMPLER_CURVES = ("path_mis", "path_mis sobol")


def llvm_sampler(curve):
    """The Mitsuba sampler of an llvm_ad_rgb curve ("independent" for the scenes' own), else
    None."""
    base = "mitsuba " + LLVM
    if curve == base:
        return "independent"
    return curve[len(base) + 1:] if curve.startswith(base + " ") else None


def samplers(curves, by):
    """Tessera's path_mis with either sampler against llvm_ad_rgb with each of its samplers:
    the Mitsuba samplers' relMSE at the equal time T, the best of them (lowest), and per
    pair the relMSE ratio at T and the ratio of wall times to the Mitsuba curve's final
    relMSE (below 1: Tessera better)."""
    mits = {llvm_sampler(n): t for n, t in by.items() if llvm_sampler(n)}
    at_t = {m: t["at_t"] for m, t in mits.items()}
    reached = [m for m in at_t if at_t[m] is not None]
    best = min(reached, key=lambda m: at_t[m]) if reached else None
    pairs = []
    for tc in SAMPLER_CURVES:
        if tc not in curves:
            continue
        for m, mt in mits.items():
            tt, ex = time_to(along(curves[tc], "seconds"), mt["final"])
            pairs.append(dict(tessera=tc, mitsuba=m, time_ratio=tt / mt["seconds"],
                              extrapolated=ex,
                              at_t_ratio=(by[tc]["at_t"] / mt["at_t"]
                                          if by[tc]["at_t"] and mt["at_t"] else None)))
    return dict(relmse_at_t=at_t, best=best, pairs=pairs)


def write_csv(path, curves_by_case):
    """compare.csv: one row per point of every curve of every case."""
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(("case", "curve", "point") + FIELDS)
        for case, curves in curves_by_case.items():
            for name, pts in curves.items():
                for i, r in enumerate(pts):
                    w.writerow([case, name, i] + [r[k] for k in FIELDS])


def read_csv(path):
    """compare.csv back as {case: {curve: [points]}}."""
    out = {}
    with open(path) as f:
        for r in csv.DictReader(f):
            out.setdefault(r["case"], {}).setdefault(r["curve"], []).append(
                {k: float(r[k]) for k in FIELDS})
    return out
