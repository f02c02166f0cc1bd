// Checks that two EXR images agree per pixel and channel within a relative tolerance:
// |a - b| <= rel * max(|a|, |b|) + abs. The small absolute term only matters for values near
// zero, where a relative bound says nothing. Also checks that both carry the same tessera.*
// metadata keys. Exit 0 when they agree, 1 when not, 2 on bad input.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>

#include "tessera/image.h"

int main(int argc, char** argv) {
    if (argc < 3) {
        std::fprintf(stderr, "usage: %s A.exr B.exr [rel=1e-5] [abs=1e-7]\n", argv[0]);
        return 2;
    }
    double rel = argc > 3 ? std::atof(argv[3]) : 1e-5, abs = argc > 4 ? std::atof(argv[4]) : 1e-7;
    try {
        tessera::Metadata ma, mb;
        tessera::Image a = tessera::readExr(argv[1], &ma), b = tessera::readExr(argv[2], &mb);
        if (a.width != b.width || a.height != b.height) {
            std::printf("size differs: %dx%d vs %dx%d\n", a.width, a.height, b.width, b.height);
            return 1;
        }
        for (auto& [k, v] : ma)
            if (k.rfind("tessera.", 0) == 0 && k != "tessera.job" && !mb.count(k)) {
                std::printf("metadata key %s missing from %s\n", k.c_str(), argv[2]);
                return 1;
            }
        size_t bad = 0, nonzero = 0;
        double worst = 0;
        for (size_t i = 0; i < a.rgb.size(); ++i) {
            double x = a.rgb[i], y = b.rgb[i];
            if (!std::isfinite(x) || !std::isfinite(y)) {
                ++bad;
                continue;
            }
            nonzero += (x != 0);
            double tol = rel * std::max(std::fabs(x), std::fabs(y)) + abs;
            double d = std::fabs(x - y);
            if (d > tol) ++bad;
            if (std::max(std::fabs(x), std::fabs(y)) > 0)
                worst = std::max(worst, d / std::max(std::fabs(x), std::fabs(y)));
        }
        std::printf(
            "%zu of %zu values outside tolerance (rel %g, abs %g); worst relative "
            "difference %.3g; %zu nonzero values\n",
            bad, a.rgb.size(), rel, abs, worst, nonzero);
        // An all-black pair would agree trivially and prove nothing.
        if (nonzero < a.rgb.size() / 4) {
            std::printf("image %s is mostly black: not a meaningful comparison\n", argv[1]);
            return 1;
        }
        return bad == 0 ? 0 : 1;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "error: %s\n", e.what());
        return 2;
    }
}
