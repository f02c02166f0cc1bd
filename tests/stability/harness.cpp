#include "harness.h"

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <mutex>

#include "tessera/render/geometry/accel.h"
#include "tessera/render/render/render.h"
#include "tessera/render/samplers/sampler.h"
#include "tessera/render/scene/parser.h"
#include "tessera/render/scene/scene.h"

namespace stab {

namespace {
std::vector<Row>& table() {
    static std::vector<Row> t;
    return t;
}
std::string& workDirRef() {
    static std::string d = (std::filesystem::temp_directory_path() / "tessera-stability").string();
    return d;
}
}  // namespace

void record(const Row& r) { table().push_back(r); }
const std::vector<Row>& rows() { return table(); }

std::string markdownTable() {
    std::string s =
        "| case | expected | measured | tolerance | invalid | pass |\n"
        "|---|---|---|---|---|---|\n";
    auto esc = [](std::string v) {
        for (size_t i = 0; (i = v.find('|', i)) != std::string::npos; i += 2) v.insert(i, "\\");
        return v;
    };
    for (const Row& r : rows())
        s += fmt::format("| {} | {} | {} | {} | {} | {} |\n", esc(r.caseId), esc(r.expected),
                         esc(r.measured), esc(r.tolerance), r.invalid, r.pass ? "yes" : "**NO**");
    return s;
}

std::string textTable() {
    size_t w[5] = {4, 8, 8, 9, 7};
    for (const Row& r : rows()) {
        w[0] = std::max(w[0], r.caseId.size());
        w[1] = std::max(w[1], r.expected.size());
        w[2] = std::max(w[2], r.measured.size());
        w[3] = std::max(w[3], r.tolerance.size());
    }
    std::string s =
        fmt::format("{:<{}}  {:<{}}  {:<{}}  {:<{}}  {:>{}}  pass\n", "case", w[0], "expected",
                    w[1], "measured", w[2], "tolerance", w[3], "invalid", w[4]);
    for (const Row& r : rows())
        s += fmt::format("{:<{}}  {:<{}}  {:<{}}  {:<{}}  {:>{}}  {}\n", r.caseId, w[0], r.expected,
                         w[1], r.measured, w[2], r.tolerance, w[3], r.invalid, w[4],
                         r.pass ? "yes" : "NO");
    return s;
}

std::string workDir() {
    // One folder per case, so that cases running as parallel ctests never share a file.
    std::filesystem::path d = workDirRef();
    if (const auto* t = ::testing::UnitTest::GetInstance()->current_test_info())
        d /= std::string(t->test_suite_name()) + "." + t->name();
    std::filesystem::create_directories(d);
    return d.string();
}
void setWorkDir(const std::string& d) { workDirRef() = d; }

void MeshData::addQuad(Point3f a, Point3f b, Point3f c, Point3f d) {
    uint32_t o = uint32_t(p.size());
    p.insert(p.end(), {a, b, c, d});
    f.push_back({o, o + 1, o + 2});
    f.push_back({o, o + 2, o + 3});
}

void MeshData::append(const MeshData& o) {
    uint32_t base = uint32_t(p.size());
    p.insert(p.end(), o.p.begin(), o.p.end());
    n.insert(n.end(), o.n.begin(), o.n.end());
    for (auto t : o.f) f.push_back({t[0] + base, t[1] + base, t[2] + base});
}

MeshData MeshData::transformed(float scale, Vector3f translate) const {
    MeshData m = *this;
    for (Point3f& q : m.p) q = q * scale + translate;
    return m;
}

MeshData MeshData::flipped() const {
    MeshData m = *this;
    for (auto& t : m.f) std::swap(t[1], t[2]);
    return m;
}

void MeshData::setFaceNormals(bool inward) {
    // Per-vertex normals equal to the face normal (vertices are not shared between faces in
    // the generated meshes), so shading and geometric normals agree up to orientation.
    n.assign(p.size(), Normal3f(0, 0, 0));
    for (auto t : f) {
        Normal3f fn = normalize(cross(p[t[1]] - p[t[0]], p[t[2]] - p[t[0]]));
        if (inward) fn = -fn;
        for (uint32_t v : t) n[v] = fn;
    }
}

std::string fmtf(double v) {
    char buf[64];
    auto r = std::to_chars(buf, buf + sizeof buf, float(v));
    return std::string(buf, r.ptr);
}
std::string vec(const Vector3f& v) { return fmtf(v.x) + "," + fmtf(v.y) + "," + fmtf(v.z); }

void writeObj(const std::string& path, const MeshData& m) {
    std::ofstream o(path);
    for (const Point3f& q : m.p)
        o << "v " << fmtf(q.x) << ' ' << fmtf(q.y) << ' ' << fmtf(q.z) << '\n';
    for (const Normal3f& q : m.n)
        o << "vn " << fmtf(q.x) << ' ' << fmtf(q.y) << ' ' << fmtf(q.z) << '\n';
    bool hasN = !m.n.empty();
    for (auto t : m.f) {
        o << 'f';
        for (uint32_t v : t) {
            o << ' ' << v + 1;
            if (hasN) o << "//" << v + 1;
        }
        o << '\n';
    }
    if (!o) throw std::runtime_error("cannot write " + path);
}

std::shared_ptr<Scene> loadGenerated(const std::string& name, const std::string& xml) {
    std::string path = workDir() + "/" + name + ".xml";
    {
        std::ofstream o(path);
        o << xml;
    }
    return loadScene(path);
}

RenderResult render(const Scene& scene, uint64_t seed, uint64_t spp) {
    LocalRenderOptions o;
    o.seed = seed;
    o.spp = spp;
    o.threads = 2;
    o.tileSize = 16;
    LocalRenderResult r = renderLocal(scene, o);
    return {r.accumulator.resolve(), r.accumulator.invalidSamples()};
}

Estimate estimateLi(const Scene& scene, const Ray3f& ray, uint64_t n, uint64_t seed) {
    auto sampler = scene.sampler()->clone();
    Estimate e;
    double m = 0, m2 = 0, rm = 0, rm2 = 0;
    uint64_t k = 0;
    for (uint64_t i = 0; i < n; ++i) {
        sampler->startSample(seed, 0, 0, i);
        uint64_t before = rayCounts().intersect;
        Color3f L = scene.integrator()->Li(scene, *sampler, ray);
        double rays = double(rayCounts().intersect - before), rd = rays - rm;
        rm += rd / double(i + 1);
        rm2 += rd * (rays - rm);
        if (!L.isValid()) {
            ++e.invalid;
            continue;
        }
        // Welford: the variance of a heavy-tailed estimator needs a stable update.
        double x = L.mean(), d = x - m;
        ++k;
        m += d / double(k);
        m2 += d * (x - m);
    }
    e.n = k;
    e.raysMean = rm;
    e.raysVar = n > 1 ? rm2 / double(n - 1) : 0.0;
    e.mean = m;
    e.se = k > 1 ? std::sqrt(m2 / double(k - 1) / double(k)) : 0.0;
    return e;
}

std::string runCommand(const std::string& cmd, int& status) {
    std::string out;
    status = -1;
    if (FILE* p = popen((cmd + " 2>&1").c_str(), "r")) {
        char buf[512];
        while (fgets(buf, sizeof buf, p)) out += buf;
        int st = pclose(p);
        status = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
    }
    return out;
}

std::string& tesseraBinary() {
    static std::string b;
    return b;
}
std::string& scenesDir() {
    static std::string d;
    return d;
}

double zCritical(double alpha, int m) {
    double a = 1.0 - std::pow(1.0 - alpha, 1.0 / double(m));
    double lo = 0, hi = 40;
    for (int i = 0; i < 200; ++i) {
        double mid = 0.5 * (lo + hi);
        (std::erfc(mid / std::sqrt(2.0)) > a ? lo : hi) = mid;
    }
    return 0.5 * (lo + hi);
}

double imageMean(const Image& img) {
    double s = 0;
    for (float v : img.rgb) s += v;
    return img.rgb.empty() ? 0.0 : s / double(img.rgb.size());
}

Comparison compareRenders(const Image& a, const Image& b, int blocks) {
    Comparison c;
    c.zCrit = zCritical(kAlpha, blocks * blocks);
    c.meanA = imageMean(a);
    c.meanB = imageMean(b);
    c.relDiff = c.meanA > 0 ? std::abs(c.meanB - c.meanA) / c.meanA : std::abs(c.meanB);
    if (a.width != b.width || a.height != b.height) return c;
    std::vector<double> s(blocks * blocks, 0), s2(blocks * blocks, 0), n(blocks * blocks, 0);
    for (int y = 0; y < a.height; ++y)
        for (int x = 0; x < a.width; ++x) {
            const float* pa = a.at(x, y);
            const float* pb = b.at(x, y);
            double d = ((pa[0] + pa[1] + pa[2]) - (pb[0] + pb[1] + pb[2])) / 3.0;
            int k = (y * blocks / a.height) * blocks + x * blocks / a.width;
            s[k] += d;
            s2[k] += d * d;
            n[k] += 1;
        }
    c.pass = true;
    for (size_t k = 0; k < s.size(); ++k) {
        double mean = s[k] / n[k];
        double var = std::max(0.0, (s2[k] - n[k] * mean * mean) / (n[k] - 1));
        double se = std::sqrt(var / n[k]);
        double z = se > 0 ? std::abs(mean) / se : (mean == 0 ? 0.0 : INFINITY);
        c.maxAbsZ = std::max(c.maxAbsZ, z);
    }
    c.pass = c.maxAbsZ <= c.zCrit;
    return c;
}

}  // namespace stab
