// A loaded scene: meshes in an Embree BVH, emitters, camera, sampler and integrator. Embree
// stays behind geometry/accel.h, which only what traces rays or builds the BVH includes.
#pragma once

#include <memory>
#include <vector>

#include "tessera/render/camera/camera.h"
#include "tessera/render/emitters/emitter.h"
#include "tessera/render/geometry/intersection.h"
#include "tessera/render/geometry/mesh.h"
#include "tessera/render/integrators/integrator.h"
#include "tessera/render/samplers/sampler.h"

namespace tessera {

class Accel;
class AreaLightTable;
class EmitterTriangles;
enum class BvhLayout;  // geometry/accel.h

class Scene : public Object {
public:
    static constexpr ObjectType kObjectType = ObjectType::Scene;
    ObjectType objectType() const override { return kObjectType; }

    explicit Scene(const PropertyList& props);
    ~Scene() override;
    void addChild(std::shared_ptr<Object> child) override;
    void activate() override;

    // Replaces the integrator before activate() (the --integrator override).
    void setIntegrator(std::shared_ptr<Integrator> integrator);
    // The BVH layout activate() builds (the --compact-bvh option); Fast unless set.
    void setBvhLayout(BvhLayout layout) { bvhLayout_ = layout; }
    // false: activate() checks the scene and sets up its lights but builds no BVH and
    // prepares no integrator (a scene read for its facts, never rendered: `tessera submit`).
    void setTraceable(bool traceable) { traceable_ = traceable; }
    bool traceable() const { return accel_ != nullptr; }

    // Closest hit within [ray.mint, ray.maxt] / any hit (shadow rays), valid after activate().
    bool rayIntersect(const Ray3f& ray, Intersection& its) const;
    bool rayOccluded(const Ray3f& ray) const;
    const Accel& accel() const { return *accel_; }

    const Camera* camera() const { return camera_.get(); }
    const Integrator* integrator() const { return integrator_.get(); }
    Integrator* integrator() { return integrator_.get(); }
    const Sampler* sampler() const { return sampler_.get(); }
    const std::vector<std::shared_ptr<Mesh>>& meshes() const { return meshes_; }
    // All emitters: area lights of meshes, point lights, lights at infinity.
    const std::vector<std::shared_ptr<Emitter>>& emitters() const { return emitters_; }
    const std::vector<const Emitter*>& infiniteEmitters() const { return infinite_; }

    // Picks one emitter uniformly (Nori's strategy); returns its selection probability.
    const Emitter* sampleEmitter(float& u, float& pdf) const;
    float emitterSelectionPdf() const { return emitters_.empty() ? 0.0f : 1.0f / emitters_.size(); }
    // The emitters as flat arrays for light sampling over SIMD lanes, where they qualify
    // (emitters/area_light_table.h) and the integrator is one the wavefront core runs
    // (Integrator::pathTracer) that samples lights; else null.
    const AreaLightTable* areaLights() const { return areaLights_.get(); }
    // The emitting meshes' triangles, for the wavefront core's last path segments
    // (geometry/emitter_triangles.h), where the integrator is a path tracer with a depth
    // limit and they are few enough; else null.
    const EmitterTriangles* emitterTriangles() const { return emitterTriangles_.get(); }

    // Radiance reaching a ray that leaves the scene (from emitters at infinity).
    Color3f evalEnvironment(const Ray3f& ray) const;

    std::string toString() const override;

private:
    std::vector<std::shared_ptr<Mesh>> meshes_;
    std::vector<std::shared_ptr<Emitter>> emitters_;
    std::vector<const Emitter*> infinite_;
    std::shared_ptr<Camera> camera_;
    std::shared_ptr<Integrator> integrator_;
    std::shared_ptr<Sampler> sampler_;
    std::unique_ptr<Accel> accel_;
    std::unique_ptr<AreaLightTable> areaLights_;
    std::unique_ptr<EmitterTriangles> emitterTriangles_;
    BvhLayout bvhLayout_;
    bool traceable_ = true;
};

}  // namespace tessera
