// Embree 3 acceleration structure over all meshes of a scene.
#pragma once

#include <embree3/rtcore.h>

#include <memory>
#include <vector>

#include "geometry/intersection.h"
#include "geometry/mesh.h"

namespace tessera {

class Accel {
public:
    Accel();
    ~Accel();
    Accel(const Accel&) = delete;
    Accel& operator=(const Accel&) = delete;

    void addMesh(const Mesh* mesh);
    void build();

    // Closest hit within [ray.mint, ray.maxt]; fills `its` from the mesh data.
    bool intersect(const Ray3f& ray, Intersection& its) const;
    // Any hit within [ray.mint, ray.maxt].
    bool occluded(const Ray3f& ray) const;

    RTCScene handle() const { return scene_; }

private:
    RTCScene scene_ = nullptr;
    std::vector<const Mesh*> meshes_;  // indexed by Embree geometry id
};

// The process-wide Embree device (created on first use).
RTCDevice embreeDevice();

}  // namespace tessera
