#!/usr/bin/env python3
"""Log-log plot of relMSE against seconds for `tessera report`.

Reads the merged convergence CSV the report writes (docs/convergence.md: one row per merged
pass, a `curve` column naming the curve), draws one line per curve (the true relMSE when
the curve has it at every point, else the estimated one, dashed) and a slope -1 guide line.

usage: plot.py CONVERGENCE.csv OUT.png [--title TITLE]
"""
import argparse
import math
import os
import sys

import matplotlib

matplotlib.use("Agg")  # no display on render machines
import matplotlib.pyplot as plt  # noqa: E402

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "python"))
import convergence_log  # noqa: E402


def points(rows):
    use_true = all(r["relmse"] is not None for r in rows)
    key = "relmse" if use_true else "est_relmse"
    pts = []
    for r in rows:
        if r[key] is None:
            continue
        t, e = r["seconds"], r[key]
        if t > 0 and e > 0:
            pts.append((t, e))
    pts.sort()
    return pts, use_true


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("csv")
    ap.add_argument("png")
    ap.add_argument("--title", default="Error against run time")
    a = ap.parse_args()
    curves = convergence_log.read(a.csv).curves()
    fig, ax = plt.subplots(figsize=(6.4, 4.6), dpi=100)
    tmin, tmax, anchors = math.inf, 0.0, []
    for name, rows in curves.items():
        pts, use_true = points(rows)
        if not pts:
            print(f"plot.py: curve {name!r} has no error values, left out", file=sys.stderr)
            continue
        ts, es = zip(*pts)
        label = name if use_true else f"{name} (estimated)"
        ax.plot(ts, es, "-o" if use_true else "--o", markersize=3, linewidth=1.4, label=label)
        tmin, tmax = min(tmin, ts[0]), max(tmax, ts[-1])
        anchors.append((ts[0], es[0]))
    if not anchors:
        print("plot.py: no curve has error values", file=sys.stderr)
        return 1
    # The guide goes through the geometric mean of the curves' first points.
    t0 = math.exp(sum(math.log(t) for t, _ in anchors) / len(anchors))
    e0 = math.exp(sum(math.log(e) for _, e in anchors) / len(anchors))
    gt = [tmin, tmax]
    ax.plot(gt, [e0 * t0 / t for t in gt], ":", color="gray", label="slope −1")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("wall-clock seconds")
    ax.set_ylabel("relMSE")
    ax.set_title(a.title)
    ax.grid(True, which="both", alpha=0.25)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(a.png)
    return 0


if __name__ == "__main__":
    sys.exit(main())
