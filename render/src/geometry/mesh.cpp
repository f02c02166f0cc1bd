#include "tessera/render/geometry/mesh.h"

#include "tessera/render/bsdfs/bsdf.h"
#include "tessera/render/core/error.h"
#include "tessera/render/core/warp.h"
#include "tessera/render/emitters/emitter.h"

namespace tessera {

void Mesh::addChild(std::shared_ptr<Object> child) {
    switch (child->objectType()) {
        case ObjectType::BSDF:
            if (bsdf_)
                throwSceneError(child->sourceLoc(), "a mesh can have only one bsdf (\"{}\")",
                                bsdf_->pluginName());
            bsdf_ = std::static_pointer_cast<BSDF>(child);
            break;
        case ObjectType::Emitter:
            if (emitter_) throwSceneError(child->sourceLoc(), "a mesh can have only one emitter");
            emitter_ = std::static_pointer_cast<Emitter>(child);
            // A point or infinite light has no use for a surface; nested, it would be taken
            // for the mesh's own emission.
            if (emitter_->isDelta() || emitter_->isInfinite())
                throwSceneError(child->sourceLoc(),
                                "a \"{}\" emitter cannot be nested inside a mesh (only area "
                                "emitters can)",
                                child->pluginName());
            emitter_->setMesh(this);
            break;
        default: Object::addChild(child);
    }
}

void Mesh::activate() {
    if (!bsdf_) {
        // Nori's default: a diffuse BSDF with albedo 0.5.
        PropertyList p;
        bsdf_ = std::static_pointer_cast<BSDF>(ObjectFactory::create("bsdf/diffuse", p));
        bsdf_->setIdentity("diffuse", loc_);
    }
}

float Mesh::triangleArea(uint32_t f) const {
    const uint32_t* t = triangle(f);
    Point3f a = position(t[0]), b = position(t[1]), c = position(t[2]);
    return 0.5f * norm(cross(b - a, c - a));
}

void Mesh::buildAreaDistribution() {
    areaDistr_.clear();
    areaDistr_.reserve(triangleCount());
    triangleNormals_.resize(triangleCount());
    orientation_.resize(triangleCount());
    for (uint32_t f = 0; f < triangleCount(); ++f) {
        areaDistr_.append(triangleArea(f));
        const uint32_t* t = triangle(f);
        Point3f p0 = position(t[0]), p1 = position(t[1]), p2 = position(t[2]);
        Normal3f n = normalize(cross(p1 - p0, p2 - p0));
        triangleNormals_[f] = n;
        Orientation o = kAsWound;
        if (hasNormals()) {
            // The interpolated normal is a convex combination of the vertex normals: when
            // all three lie on one side of the triangle, so does it everywhere.
            int above = 0, below = 0;
            for (int k = 0; k < 3; ++k) {
                float d = dot(normal(t[k]), n);
                above += d > 0;
                below += d < 0;
            }
            o = above == 3 ? kAsWound : below == 3 ? kFlipped : kMixed;
        }
        orientation_[f] = o;
    }
    area_ = areaDistr_.normalize();
}

MeshSample Mesh::samplePosition(Point2f s) const {
    MeshSample r;
    if (!(area_ > 0)) return r;
    float u = s.x;
    uint32_t f = uint32_t(areaDistr_.sampleReuse(u));
    Point2f b = warp::squareToUniformTriangle({u, s.y});
    const uint32_t* t = triangle(f);
    Point3f p0 = position(t[0]), p1 = position(t[1]), p2 = position(t[2]);
    r.p = p0 * (1 - b.x - b.y) + p1 * b.x + p2 * b.y;
    // The geometric normal, oriented like the shading normals so that one-sided emitters
    // shine to the side the modeller meant.
    r.n = triangleNormals_[f];
    if (orientation_[f] == kFlipped) {
        r.n = -r.n;
    } else if (orientation_[f] == kMixed) {
        Normal3f sn = normal(t[0]) * (1 - b.x - b.y) + normal(t[1]) * b.x + normal(t[2]) * b.y;
        if (dot(sn, r.n) < 0) r.n = -r.n;
    }
    r.pdfArea = 1.0f / area_;
    return r;
}

size_t Mesh::memoryBytes() const {
    return positions_.capacity() * sizeof(float) + normals_.capacity() * sizeof(float) +
           uvs_.capacity() * sizeof(float) + indices_.capacity() * sizeof(uint32_t) +
           triangleNormals_.capacity() * sizeof(Normal3f) +
           orientation_.capacity() * sizeof(Orientation);
}

}  // namespace tessera
