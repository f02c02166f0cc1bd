#!/usr/bin/env python3
"""Where the equal-spp error of bench/sampler/ratios.sh sits: per pixel, the relMSE of the
images against the reference (its own per-pixel noise, from its halves, subtracted), mean
over seeds; then the share of the independent error in the worst 1%, 5% and 20% of pixels
(by independent + sobol error) and the ratio sobol / independent on those and on the rest.

usage (the project venv's Python, which has numpy and Mitsuba's EXR reader):
  "$(scripts/venv.sh tools/mitsuba/requirements.txt)" bench/sampler/pixel_split.py \\
      OUT_DIR SCENE_BASE INTEGRATOR [RES] [REF_SPP] [SEEDS]
  e.g. OUT cbox path_mis 64 4096 "1 2 3 4 5 6 7 8" (the arguments ratios.sh was given)
"""
import sys

import mitsuba as mi
import numpy as np


def load(path):
    bmp = mi.Bitmap(path).convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.Float32, srgb_gamma=False)
    return np.array(bmp)[:, :, :3]


def main():
    if len(sys.argv) < 4:
        sys.exit(__doc__)
    out, base, integ = sys.argv[1:4]
    res = sys.argv[4] if len(sys.argv) > 4 else "128"
    ref_spp = sys.argv[5] if len(sys.argv) > 5 else "8192"
    seeds = (sys.argv[6] if len(sys.argv) > 6 else "1 2 3").split()
    mi.set_variant("scalar_rgb")
    ref_name = "%s/ref-%s-%s-%s-%s" % (out, base, integ, res, ref_spp)
    ref = load(ref_name + ".exr")
    den = ref * ref + 0.01
    own = ((load(ref_name + ".half0.exr") - load(ref_name + ".half1.exr")) ** 2 / den).mean(axis=2) / 4
    err = {}
    for v in ("independent", "sobol"):
        per_seed = [((load("%s/%s-%s-%s-%s.exr" % (out, base, integ, v, s)) - ref) ** 2 / den).mean(axis=2)
                    for s in seeds]
        err[v] = (np.mean(per_seed, axis=0) - own).ravel()
    ind, sob = err["independent"], err["sobol"]
    order = np.argsort(-(ind + sob))
    print("%s %s: ratio sobol / independent %.3f" % (base, integ, sob.sum() / ind.sum()))
    for frac in (0.01, 0.05, 0.2):
        k = int(len(order) * frac)
        top, rest = order[:k], order[k:]
        print("  worst %2.0f%% of pixels: %3.0f%% of the independent error, ratio %.3f; the rest %.3f"
              % (100 * frac, 100 * ind[top].sum() / ind.sum(), sob[top].sum() / ind[top].sum(),
                 sob[rest].sum() / ind[rest].sum()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
