#pragma once

#include <array>
#include <memory>

#include "tessera/render/camera/camera_lanes.h"
#include "tessera/render/camera/convention.h"
#include "tessera/render/core/ray.h"
#include "tessera/render/filters/rfilter.h"
#include "tessera/render/scene/object.h"

namespace tessera {

class Camera : public Object {
public:
    static constexpr ObjectType kObjectType = ObjectType::Camera;
    ObjectType objectType() const override { return kObjectType; }

    // `samplePosition` is in pixels over [0, width] x [0, height]; returns the importance
    // weight of the ray (1 for a pinhole).
    virtual Color3f sampleRay(Ray3f& ray, const Point2f& samplePosition,
                              const Point2f& apertureSample) const = 0;
    // The rays of many film positions at once over SIMD lanes (camera_lanes.h), the same as
    // sampleRay's bit for bit, each of weight 1. False, having written nothing, where the
    // camera has no such kernel (it uses its aperture, or weighs its rays) or the CPU has no
    // SIMD target: the caller then asks sampleRay for each.
    virtual bool sampleRays(const CameraRayLanes& lanes) const {
        (void)lanes;
        return false;
    }

    // For the image's EXR header, as pbrt-v4 writes them (row-major, for column vectors):
    // world to camera space, and world to OpenEXR's NDC ((0, 0) at the image's top left,
    // (1, 1) at its bottom right, after the division by w). False: the camera has none.
    virtual bool headerMatrices(std::array<float, 16>& worldToCamera,
                                std::array<float, 16>& worldToNdc) const {
        (void)worldToCamera;
        (void)worldToNdc;
        return false;
    }

    int width() const { return width_; }
    int height() const { return height_; }
    const ReconstructionFilter* filter() const { return filter_.get(); }

    // Set by the parser before activate(); never guessed from the scene.
    void setConvention(CameraConvention c) { convention_ = c; }
    CameraConvention convention() const { return convention_; }

    void addChild(std::shared_ptr<Object> child) override;
    void activate() override;

protected:
    int width_ = 1280, height_ = 720;
    std::shared_ptr<ReconstructionFilter> filter_;
    CameraConvention convention_ = CameraConvention::Nori;
};

}  // namespace tessera
