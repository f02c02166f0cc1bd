// What the samplers cost, in one run:
//
// 1. Their batched draw (Sampler::values) alone, on every Highway target this build compiles
//    that the CPU supports, in nanoseconds per number: calls as the wavefront makes them
//    (lanes of 4x4 pixel blocks at one sample index, 6 dimensions from an even one). The
//    SCALAR row is the samplers' scalar loop.
// 2. CPU seconds per camera sample of whole local renders of scenes/cbox/cbox.xml on one
//    thread, direct_mis and path_mis, with sobol and zsobol over independent: the renders of
//    one round run in turn (independent, sobol, zsobol), the ratio is taken within the round,
//    and the median over the rounds is printed with its min and max.
//
//   build/bin/tessera_bench_sampler [--rounds 3] [--size 256] [--direct-spp 64]
//       [--path-spp 16] [--target AVX2] [--skip-kernels] [--skip-renders] [--check 1.10]
//
// --target renders with that target only (as a CPU without the better ones would); --check R
// exits 1 when a median ratio is above R. Quote the load average printed before and after:
// a busy machine moves the times, less so the ratios.
#include <hwy/targets.h>
#include <sys/resource.h>
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "tessera/render/render/render.h"
#include "tessera/render/samplers/sampler.h"
#include "tessera/render/scene/parser.h"
#include "tessera/render/scene/scene.h"

namespace {

using namespace tessera;

const char* const kSamplers[] = {"independent", "sobol", "zsobol"};

double cpuSeconds() {
    timespec t;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
    return double(t.tv_sec) + 1e-9 * double(t.tv_nsec);
}

void printLoad(const char* when) {
    double load[3] = {0, 0, 0};
    if (getloadavg(load, 3) == 3)
        std::printf("load average %s: %.2f %.2f %.2f\n", when, load[0], load[1], load[2]);
}

std::shared_ptr<Sampler> makeSampler(const char* name) {
    PropertyList p;
    p.setInteger("sampleCount", 64);
    return std::static_pointer_cast<Sampler>(
        ObjectFactory::create(std::string("sampler/") + name, p));
}

// Nanoseconds per number of values() calls shaped like the wavefront's.
double kernelNanoseconds(const Sampler& s) {
    const uint32_t n = 256, count = 6;
    std::vector<SampleId> ids(n);
    std::vector<uint32_t> first(n), lanes(n);
    std::vector<float> out(size_t(n) * count);
    double seconds = 0;
    uint64_t numbers = 0;
    for (uint64_t round = 0; seconds < 0.3; ++round) {
        for (uint32_t i = 0; i < n; ++i) {
            const uint32_t block = i / 16, x = (block % 4) * 4 + i % 4,
                           y = (block / 4) * 4 + i / 4 % 4;
            ids[i] = makeSampleId(7, x, y, round % 64);
            first[i] = 4 + 6 * uint32_t(round % 8);
            lanes[i] = i;
        }
        s.prepare(ids.data(), lanes.data(), n);
        const double t0 = cpuSeconds();
        for (int rep = 0; rep < 200; ++rep)
            s.values(ids.data(), first.data(), lanes.data(), n, count, out.data());
        seconds += cpuSeconds() - t0;
        numbers += 200ull * n * count;
    }
    return 1e9 * seconds / double(numbers);
}

void kernels() {
    std::printf("\nbatched draw, ns per number (256 lanes x 6 dimensions a call)\n");
    std::printf("%-8s %12s %12s %12s\n", "target", kSamplers[0], kSamplers[1], kSamplers[2]);
    for (int64_t target : hwy::SupportedAndGeneratedTargets()) {
        hwy::SetSupportedTargetsForTest(target);
        std::printf("%-8s", hwy::TargetName(target));
        for (const char* name : kSamplers)
            std::printf(" %12.2f", kernelNanoseconds(*makeSampler(name)));
        std::printf("\n");
    }
    hwy::SetSupportedTargetsForTest(0);
}

struct RenderCase {
    const char* integrator;
    uint64_t spp;
};

double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

// Returns the largest median ratio.
double renders(const std::vector<RenderCase>& cases, int rounds, int size) {
    double worst = 0;
    std::printf("\nCPU per camera sample over independent, cbox %dx%d, 1 thread, %d rounds\n", size,
                size, rounds);
    std::printf("%-11s %-7s %10s %22s %22s\n", "integrator", "spp", "indep. us", "sobol (min-max)",
                "zsobol (min-max)");
    for (const RenderCase& c : cases) {
        ParseOptions po;
        po.integratorOverride = c.integrator;
        po.widthOverride = po.heightOverride = size;
        std::vector<std::shared_ptr<Scene>> scenes;
        for (const char* name : kSamplers) {
            po.samplerOverride = name;
            scenes.push_back(loadScene(std::string(TESSERA_SCENES_DIR) + "/cbox/cbox.xml", po));
        }
        LocalRenderOptions o;
        o.spp = c.spp;
        o.threads = 1;
        std::vector<double> perSample[3], ratio[3];
        for (int r = 0; r < rounds; ++r)
            for (int k = 0; k < 3; ++k) {
                const double t0 = cpuSeconds();
                LocalRenderResult res = renderLocal(*scenes[k], o);
                const double t = cpuSeconds() - t0;
                perSample[k].push_back(t / double(res.accumulator.totalSamples()));
                ratio[k].push_back(perSample[k].back() / perSample[0].back());
            }
        std::printf("%-11s %-7llu %10.3f", c.integrator, (unsigned long long)c.spp,
                    1e6 * median(perSample[0]));
        for (int k = 1; k < 3; ++k) {
            const auto [lo, hi] = std::minmax_element(ratio[k].begin(), ratio[k].end());
            std::printf("   %6.3f (%5.3f-%5.3f)", median(ratio[k]), *lo, *hi);
            worst = std::max(worst, median(ratio[k]));
        }
        std::printf("\n");
    }
    return worst;
}

}  // namespace

int main(int argc, char** argv) {
    int rounds = 3, size = 256;
    uint64_t directSpp = 64, pathSpp = 16;
    bool doKernels = true, doRenders = true;
    double check = 0;
    std::string target;
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        auto value = [&]() -> const char* {
            if (i + 1 >= argc) {
                std::fprintf(stderr, "tessera_bench_sampler: %s needs a value\n", a.c_str());
                std::exit(2);
            }
            return argv[++i];
        };
        if (a == "--rounds")
            rounds = std::max(1, std::atoi(value()));
        else if (a == "--size")
            size = std::max(8, std::atoi(value()));
        else if (a == "--direct-spp")
            directSpp = std::strtoull(value(), nullptr, 10);
        else if (a == "--path-spp")
            pathSpp = std::strtoull(value(), nullptr, 10);
        else if (a == "--target")
            target = value();
        else if (a == "--check")
            check = std::atof(value());
        else if (a == "--skip-kernels")
            doKernels = false;
        else if (a == "--skip-renders")
            doRenders = false;
        else {
            std::fprintf(stderr,
                         "tessera_bench_sampler: unknown argument %s (see the source's header)\n",
                         a.c_str());
            return 2;
        }
    }
    printLoad("before");
    std::string targets;
    for (int64_t t : hwy::SupportedAndGeneratedTargets())
        targets += std::string(targets.empty() ? "" : " ") + hwy::TargetName(t);
    std::printf("Highway targets compiled and supported here: %s\n", targets.c_str());
    if (doKernels) kernels();
    double worst = 0;
    if (doRenders) {
        if (!target.empty()) {
            int64_t chosen = 0;
            for (int64_t t : hwy::SupportedAndGeneratedTargets())
                if (target == hwy::TargetName(t)) chosen = t;
            if (!chosen) {
                std::fprintf(stderr, "tessera_bench_sampler: no target %s here (there are: %s)\n",
                             target.c_str(), targets.c_str());
                return 2;
            }
            hwy::SetSupportedTargetsForTest(chosen);
        }
        std::printf("\nrenders on %s\n", target.empty() ? "the best target" : target.c_str());
        worst = renders({{"direct_mis", directSpp}, {"path_mis", pathSpp}}, rounds, size);
        hwy::SetSupportedTargetsForTest(0);
    }
    printLoad("after");
    if (check > 0 && worst > check) {
        std::printf("check failed: a median ratio is %.3f, above %.3f\n", worst, check);
        return 1;
    }
    if (check > 0) std::printf("check passed: every median ratio is at most %.3f\n", check);
    return 0;
}
