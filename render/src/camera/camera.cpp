#include "tessera/render/camera/camera.h"

#include "tessera/render/core/error.h"

namespace tessera {

void Camera::addChild(std::shared_ptr<Object> child) {
    if (child->objectType() != ObjectType::ReconstructionFilter) return Object::addChild(child);
    if (filter_) throwSceneError(child->sourceLoc(), "a camera can have only one rfilter");
    filter_ = std::static_pointer_cast<ReconstructionFilter>(child);
}

void Camera::activate() {
    if (!filter_) {
        // Nori's default: Gaussian, radius 2, stddev 0.5.
        PropertyList p;
        filter_ = std::static_pointer_cast<ReconstructionFilter>(
            ObjectFactory::create("rfilter/gaussian", p));
        filter_->setIdentity("gaussian", loc_);
    }
}

}  // namespace tessera
