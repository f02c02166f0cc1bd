#include "tessera/render/emitters/area_light_table.h"

#include "tessera/render/geometry/mesh.h"

namespace tessera {

namespace {

// Appends one triangle's vertices and emitting normal.
void appendTriangle(AreaLightTable& t, const Point3f& p0, const Point3f& p1, const Point3f& p2,
                    const Normal3f& n) {
    t.p0x.push_back(p0.x), t.p0y.push_back(p0.y), t.p0z.push_back(p0.z);
    t.p1x.push_back(p1.x), t.p1y.push_back(p1.y), t.p1z.push_back(p1.z);
    t.p2x.push_back(p2.x), t.p2y.push_back(p2.y), t.p2z.push_back(p2.z);
    t.nx.push_back(n.x), t.ny.push_back(n.y), t.nz.push_back(n.z);
}

// An emitter without an area to sample: one zero triangle and the CDF {0, 1}, so that every
// index the kernels compute stays inside the arrays.
void appendNothing(AreaLightTable& t) {
    t.firstTriangle.push_back(int32_t(t.p0x.size()));
    t.triangleCount.push_back(1);
    t.firstCdf.push_back(int32_t(t.cdf.size()));
    t.hasArea.push_back(0);
    appendTriangle(t, {}, {}, {}, {});
    t.settled.push_back(0);
    t.cdf.push_back(0.0f);
    t.cdf.push_back(1.0f);
}

}  // namespace

std::unique_ptr<AreaLightTable> AreaLightTable::build(
    const std::vector<std::shared_ptr<Emitter>>& emitters) {
    if (emitters.empty()) return nullptr;
    size_t triangles = 0;
    for (const auto& e : emitters) {
        const Mesh* mesh = e->mesh();
        if (!e->uniformAreaRadiance() || !mesh) return nullptr;
        triangles += mesh->triangleCount();
    }
    if (triangles > kMaxTriangles) return nullptr;

    auto t = std::make_unique<AreaLightTable>();
    for (const auto& e : emitters) {
        const Mesh& mesh = *e->mesh();
        const Color3f& radiance = *e->uniformAreaRadiance();
        t->radianceR.push_back(radiance.r);
        t->radianceG.push_back(radiance.g);
        t->radianceB.push_back(radiance.b);
        const DiscretePDF& d = mesh.areaDistribution();
        // Mesh::samplePosition samples nothing without an area.
        if (!(mesh.surfaceArea() > 0) || d.size() != mesh.triangleCount() || d.size() == 0) {
            t->pdfArea.push_back(0.0f);
            appendNothing(*t);
            continue;
        }
        t->pdfArea.push_back(1.0f / mesh.surfaceArea());
        t->firstTriangle.push_back(int32_t(t->p0x.size()));
        t->triangleCount.push_back(int32_t(d.size()));
        t->firstCdf.push_back(int32_t(t->cdf.size()));
        t->hasArea.push_back(1);
        t->maxTriangles = std::max(t->maxTriangles, int32_t(d.size()));
        for (uint32_t f = 0; f < d.size(); ++f) {
            Normal3f n;
            if (!mesh.fixedEmitterNormal(f, n)) return nullptr;
            const uint32_t* v = mesh.triangle(f);
            appendTriangle(*t, mesh.position(v[0]), mesh.position(v[1]), mesh.position(v[2]), n);
            t->settled.push_back(int32_t(d.settle(f)));
        }
        t->cdf.insert(t->cdf.end(), d.cdf().begin(), d.cdf().end());
    }
    return t;
}

size_t AreaLightTable::memoryBytes() const {
    size_t b = 0;
    auto add = [&b](const auto& v) { b += v.capacity() * sizeof(v[0]); };
    for (const auto* v : {&firstTriangle, &triangleCount, &firstCdf, &hasArea, &settled}) add(*v);
    for (const auto* v : {&pdfArea, &radianceR, &radianceG, &radianceB, &p0x, &p0y, &p0z, &p1x,
                          &p1y, &p1z, &p2x, &p2y, &p2z, &nx, &ny, &nz, &cdf})
        add(*v);
    return b;
}

}  // namespace tessera
