"""The plot of part A (matplotlib, from the project venv)."""
import os

import curves


# One colour per curve across the panels.
COLOURS = {"path_mats": "C0", "path_ems": "C1", "path_mis": "C2", "direct_mis": "C4",
           "mitsuba llvm_ad_rgb": "C3", "mitsuba scalar_rgb": "C5", "path_mis sobol": "C6",
           "direct_mis sobol": "k", "mitsuba llvm_ad_rgb ldsampler": "C7",
           "mitsuba llvm_ad_rgb multijitter": "C8", "mitsuba llvm_ad_rgb orthogonal": "C9"}


def plot(out, results):
    """OUT/compare.png: per case, relMSE against wall and CPU seconds (from OUT/compare.csv)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    cs = results["cases"]
    fig, axs = plt.subplots(2, len(cs), figsize=(5.2 * len(cs), 8.4), dpi=100, squeeze=False)
    cv = curves.read_csv(os.path.join(out, "compare.csv"))
    for col, c in enumerate(cs):
        for row, (key, label, tref) in enumerate((("seconds", "wall-clock seconds (2 cores)", c["t_equal"]),
                                                   ("cpu_seconds", "CPU seconds (all threads)", c["cpu_equal"]))):
            ax = axs[row][col]
            case_curves = cv[c["name"]]
            for name, pts in case_curves.items():
                style = "--s" if name.startswith("mitsuba") else "-o"
                ax.plot([p[key] for p in pts], [p["relmse"] for p in pts], style, markersize=3,
                        linewidth=1.3, label=name, color=COLOURS.get(name))
            t0 = min(p[0][key] for p in case_curves.values())
            t1 = max(p[-1][key] for p in case_curves.values())
            pm = case_curves["path_mis"][0]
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
    fig.savefig(os.path.join(out, "compare.png"))
