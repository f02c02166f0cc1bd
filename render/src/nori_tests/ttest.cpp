/* Plugin `ttest` (test): Nori's Student's t-test.
 *
 * Parameters:
 *   float   significanceLevel  overall level, Šidák-corrected over all cases (default 0.01)
 *   string  angles             incidence angles in degrees, for BSDF children (theta from
 *                              the normal, phi = 0; above 90 the light arrives from below)
 *   string  references         expected values: one per angle per BSDF, or one per scene
 *   integer sampleCount        samples per case (default 100000)
 *
 * With BSDF children: the mean luminance of the BSDF sample weight for each incidence angle.
 * With scene children: the mean luminance of camera weight times radiance over camera rays
 * through uniformly random image positions. Each mean is tested against its reference.
 */
#include <fmt/format.h>
#include <tbb/parallel_for.h>

#include <cmath>
#include <sstream>

#include "tessera/render/bsdfs/bsdf.h"
#include "tessera/render/camera/camera.h"
#include "tessera/render/core/sampler_rng.h"
#include "tessera/render/integrators/path_tracer.h"
#include "tessera/render/nori_tests/hypothesis.h"
#include "tessera/render/nori_tests/test.h"
#include "tessera/render/render/wavefront.h"
#include "tessera/render/scene/scene.h"

namespace tessera {

namespace {

std::vector<float> parseList(const PropertyList& p, const std::string& name) {
    std::vector<float> out;
    if (!p.has(name)) return out;
    std::string s = p.getString(name);
    for (char& c : s)
        if (c == ',') c = ' ';
    std::istringstream in(s);
    std::string tok;
    while (in >> tok) {
        char* end = nullptr;
        float v = std::strtof(tok.c_str(), &end);
        if (end == tok.c_str() || *end || !std::isfinite(v))
            p.fail(name, "\"" + tok + "\" is not a number");
        out.push_back(v);
    }
    return out;
}

// Mean and variance of many samples, accumulated in fixed chunks and merged in order
// (Chan et al.), so the result does not depend on the thread count.
struct Moments {
    double n = 0, mean = 0, m2 = 0;
    void add(double x) {
        n += 1;
        double d = x - mean;
        mean += d / n;
        m2 += d * (x - mean);
    }
    void merge(const Moments& o) {
        if (o.n == 0) return;
        double tot = n + o.n, d = o.mean - mean;
        mean += d * o.n / tot;
        m2 += o.m2 + d * d * n * o.n / tot;
        n = tot;
    }
    double variance() const { return n > 1 ? m2 / (n - 1) : 0; }
};

template <typename F>
Moments parallelMoments(long long count, F&& sampleFn) {
    const long long chunk = 4096;
    long long chunks = (count + chunk - 1) / chunk;
    std::vector<Moments> parts(static_cast<size_t>(chunks));
    tbb::parallel_for(0LL, chunks, [&](long long c) {
        long long a = c * chunk, b = std::min(count, a + chunk);
        sampleFn(a, b, parts[size_t(c)]);
    });
    Moments all;
    for (auto& m : parts) all.merge(m);
    return all;
}

}  // namespace

class StudentsTTest final : public Test {
public:
    explicit StudentsTTest(const PropertyList& p) {
        significance_ = p.getFloat("significanceLevel", 0.01f);
        if (!(significance_ > 0 && significance_ < 1))
            p.fail("significanceLevel", "must lie in (0, 1)");
        angles_ = parseList(p, "angles");
        references_ = parseList(p, "references");
        sampleCount_ = p.getInteger("sampleCount", 100000);
        if (sampleCount_ < 2) p.fail("sampleCount", "must be at least 2");
        if (!p.has("references")) p.fail("references", "is required");
    }

    void addChild(std::shared_ptr<Object> c) override {
        if (c->objectType() == ObjectType::BSDF)
            bsdfs_.push_back(std::static_pointer_cast<BSDF>(c));
        else if (c->objectType() == ObjectType::Scene)
            scenes_.push_back(std::static_pointer_cast<Scene>(c));
        else
            Object::addChild(c);
    }

    void activate() override {
        if (!bsdfs_.empty() && !scenes_.empty())
            throwSceneError(loc_, "a ttest cannot test BSDFs and scenes at the same time");
        if (bsdfs_.empty() && scenes_.empty())
            throwSceneError(loc_, "a ttest needs <bsdf> or <scene> children");
        if (!bsdfs_.empty()) {
            if (angles_.empty()) throwSceneError(loc_, "a ttest of BSDFs needs \"angles\"");
            if (references_.size() != angles_.size() * bsdfs_.size())
                throwSceneError(loc_, "{} references for {} angles x {} BSDFs", references_.size(),
                                angles_.size(), bsdfs_.size());
        } else if (references_.size() != scenes_.size()) {
            throwSceneError(loc_, "{} references for {} scenes", references_.size(),
                            scenes_.size());
        }
    }

    bool run(const TestRunOptions& opts, std::FILE* out) const override {
        int numTests = int(references_.size());
        int total = 0, passed = 0;
        size_t ref = 0;
        for (size_t bi = 0; bi < bsdfs_.size(); ++bi) {
            const BSDF& bsdf = *bsdfs_[bi];
            for (size_t ai = 0; ai < angles_.size(); ++ai, ++ref) {
                float theta = degToRad(angles_[ai]);
                Vector3f wi(std::sin(theta), 0.0f, std::cos(theta));
                Moments m =
                    parallelMoments(sampleCount_, [&](long long a, long long b, Moments& acc) {
                        for (long long k = a; k < b; ++k) {
                            uint64_t key =
                                hashKey(opts.seed, uint32_t(bi), uint32_t(ai), uint64_t(k));
                            Point2f s(sampleDimension(key, 0), sampleDimension(key, 1));
                            BSDFQueryRecord r(wi);
                            acc.add(double(bsdf.sample(r, s).luminance()));
                        }
                    });
                auto res = hypothesis::studentsTTest(m.mean, m.variance(), references_[ref],
                                                     sampleCount_, significance_, numTests);
                report(out, fmt::format("{} at {} deg", bsdf.toString(), angles_[ai]), m,
                       references_[ref], res);
                ++total;
                passed += res.passed;
            }
        }
        for (size_t si = 0; si < scenes_.size(); ++si, ++ref) {
            const Scene& scene = *scenes_[si];
            const Camera& cam = *scene.camera();
            const Integrator& integ = *scene.integrator();
            Moments m = parallelMoments(sampleCount_, [&](long long a, long long b, Moments& acc) {
                auto sampler = scene.sampler()->clone();
                if (const PathTracer* pt = integ.pathTracer()) {
                    // The path tracers run on the wavefront renderer, as in a render.
                    static thread_local PathBatch batch;
                    tracePaths(
                        scene, *pt, *sampler, batch, uint64_t(b - a),
                        Point2f(float(cam.width()), float(cam.height())),
                        [&](uint64_t k, SampleId& id, Point2f& origin) {
                            id = makeSampleId(opts.seed, uint32_t(si), 0, uint64_t(a) + k);
                            origin = Point2f(0.0f, 0.0f);
                        },
                        [&](uint64_t, const Color3f& L) { acc.add(double(L.luminance())); });
                    return;
                }
                for (long long k = a; k < b; ++k) {
                    sampler->startSample(opts.seed, uint32_t(si), 0, uint64_t(k));
                    Point2f u = sampler->next2D();
                    Point2f pos(u.x * float(cam.width()), u.y * float(cam.height()));
                    Ray3f ray;
                    Color3f v = cam.sampleRay(ray, pos, sampler->next2D());
                    v *= integ.Li(scene, *sampler, ray);
                    acc.add(double(v.luminance()));
                }
            });
            auto res = hypothesis::studentsTTest(m.mean, m.variance(), references_[ref],
                                                 sampleCount_, significance_, numTests);
            report(out, fmt::format("scene {}: {}", si + 1, scene.toString()), m, references_[ref],
                   res);
            ++total;
            passed += res.passed;
        }
        fmt::print(out, "ttest: {}/{} passed (significance {} over {} cases, Sidak level {:.3g})\n",
                   passed, total, significance_, numTests,
                   hypothesis::sidak(significance_, numTests));
        return passed == total;
    }

private:
    static void report(std::FILE* out, const std::string& what, const Moments& m, double ref,
                       const hypothesis::Result& r) {
        fmt::print(out,
                   "  [{}] {}: mean {:.6g} (variance {:.3g}, n {}), reference {:.6g}, "
                   "t = {:.4g}, p = {:.4g} (level {:.3g}){}\n",
                   r.passed ? "pass" : "FAIL", what, m.mean, m.variance(), m.n, ref, r.statistic,
                   r.pValue, r.alpha, r.message.empty() ? "" : "; " + r.message);
        std::fflush(out);
    }

    float significance_;
    std::vector<float> angles_, references_;
    long long sampleCount_;
    std::vector<std::shared_ptr<BSDF>> bsdfs_;
    std::vector<std::shared_ptr<Scene>> scenes_;
};

TESSERA_REGISTER_CLASS(StudentsTTest, "ttest");

}  // namespace tessera
