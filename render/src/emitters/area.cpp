/* Plugin `area` (emitter): diffuse area light on the mesh it is nested in. One-sided: it
 * emits on the side its normal points to (the triangle winding, oriented like the vertex
 * normals when the mesh has them).
 *
 * Parameters:
 *   color radiance  emitted radiance (required)
 *
 * Sampled uniformly by area over the mesh's triangles; densities are converted to solid
 * angle at the lit point.
 */
#include "tessera/render/emitters/emitter.h"
#include "tessera/render/geometry/mesh.h"

namespace tessera {

class AreaLight final : public Emitter {
public:
    explicit AreaLight(const PropertyList& p) {
        radiance_ = p.getColor("radiance");
        if (!radiance_.isValid()) p.fail("radiance", "must be finite and non-negative");
    }

    Color3f sample(EmitterQueryRecord& rec, const Point2f& s) const override {
        MeshSample ms = mesh_->samplePosition(s);
        if (!(ms.pdfArea > 0)) return Color3f(0.0f);
        rec = EmitterQueryRecord(rec.ref, ms.p, ms.n);
        rec.pdf = toSolidAngle(ms.pdfArea, rec);
        if (!(rec.pdf > 0)) return Color3f(0.0f);
        return eval(rec) / rec.pdf;
    }
    Color3f eval(const EmitterQueryRecord& rec) const override {
        return dot(rec.n, rec.wi) < 0 ? radiance_ : Color3f(0.0f);
    }
    float pdf(const EmitterQueryRecord& rec) const override {
        return toSolidAngle(mesh_->pdfArea(), rec);
    }
    const Color3f* uniformAreaRadiance() const override { return &radiance_; }
    Color3f power() const override {
        return mesh_ ? radiance_ * (kPi * mesh_->surfaceArea()) : Color3f(0.0f);
    }
    std::string toString() const override {
        return "area(radiance=" + tessera::toString(radiance_) + ")";
    }

private:
    // dA -> dω: pdf_A * dist^2 / cos at the light. A back-facing or exactly grazing point has
    // density 0 (it emits nothing towards ref), never infinity.
    static float toSolidAngle(float pdfArea, const EmitterQueryRecord& rec) {
        float cosL = -dot(rec.n, rec.wi);
        if (!(cosL > 0) || !(rec.dist > 0)) return 0.0f;
        float pdf = pdfArea * rec.dist * rec.dist / cosL;
        return std::isfinite(pdf) ? pdf : 0.0f;
    }
    Color3f radiance_;
};

TESSERA_REGISTER_CLASS(AreaLight, "area");

}  // namespace tessera
