// Triangle mesh: world-space vertices and the optional attributes its file provides.
#pragma once

#include <memory>
#include <vector>

#include "tessera/render/core/dpdf.h"
#include "tessera/render/core/frame.h"
#include "tessera/render/scene/object.h"

namespace tessera {

class BSDF;
class Emitter;

struct MeshSample {
    Point3f p;
    Normal3f n;  // geometric normal, following the triangle's winding
    float pdfArea = 0;
};

class Mesh : public Object {
public:
    static constexpr ObjectType kObjectType = ObjectType::Mesh;
    ObjectType objectType() const override { return kObjectType; }

    void addChild(std::shared_ptr<Object> child) override;
    void activate() override;

    size_t vertexCount() const { return positions_.size() / 3; }
    size_t triangleCount() const { return indices_.size() / 3; }
    Point3f position(uint32_t v) const {
        return {positions_[3 * v], positions_[3 * v + 1], positions_[3 * v + 2]};
    }
    bool hasNormals() const { return !normals_.empty(); }
    bool hasUVs() const { return !uvs_.empty(); }
    Normal3f normal(uint32_t v) const {
        return {normals_[3 * v], normals_[3 * v + 1], normals_[3 * v + 2]};
    }
    Point2f uv(uint32_t v) const { return {uvs_[2 * v], uvs_[2 * v + 1]}; }
    const uint32_t* triangle(uint32_t f) const { return &indices_[3 * f]; }
    float triangleArea(uint32_t f) const;
    float surfaceArea() const { return area_; }

    // Embree reads vertices straight from here; it may read 4 bytes past the last one.
    const float* positionData() const { return positions_.data(); }
    const uint32_t* indexData() const { return indices_.data(); }

    const BSDF* bsdf() const { return bsdf_.get(); }
    const Emitter* emitter() const { return emitter_.get(); }
    std::shared_ptr<Emitter> emitterPtr() const { return emitter_; }

    // Builds the area distribution used by samplePosition(); done only for emitters.
    void buildAreaDistribution();
    // Uniform by area over the non-degenerate triangles.
    MeshSample samplePosition(Point2f s) const;
    float pdfArea() const { return area_ > 0 ? 1.0f / area_ : 0.0f; }
    // The distribution samplePosition() picks triangles from.
    const DiscretePDF& areaDistribution() const { return areaDistr_; }
    // The normal samplePosition() gives every point of triangle f, or false where it depends
    // on the point (vertex normals on both sides of the triangle).
    bool fixedEmitterNormal(uint32_t f, Normal3f& n) const {
        if (orientation_[f] == kMixed) return false;
        n = orientation_[f] == kFlipped ? -triangleNormals_[f] : triangleNormals_[f];
        return true;
    }

    // Drops the shading-normal array (when the integrator never reads it).
    void dropNormals() {
        normals_.clear();
        normals_.shrink_to_fit();
        // Without vertex normals an emitter shines along its winding.
        orientation_.assign(orientation_.size(), kAsWound);
    }
    void dropUVs() {
        uvs_.clear();
        uvs_.shrink_to_fit();
    }
    size_t memoryBytes() const;

protected:
    // Filled by the loader plugin. positions_ holds one extra padding float (see above).
    std::vector<float> positions_;
    std::vector<float> normals_;
    std::vector<float> uvs_;
    std::vector<uint32_t> indices_;
    std::shared_ptr<BSDF> bsdf_;
    std::shared_ptr<Emitter> emitter_;
    DiscretePDF areaDistr_;
    float area_ = 0;
    // Emitters only, per triangle: the unit geometric normal, and how the vertex normals
    // orient it (kAsWound, kFlipped, or kMixed: decided per sampled point).
    enum Orientation : uint8_t { kAsWound, kFlipped, kMixed };
    std::vector<Normal3f> triangleNormals_;
    std::vector<Orientation> orientation_;
};

}  // namespace tessera
