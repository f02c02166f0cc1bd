#include "tessera/render/scene/scene.h"

#include "tessera/render/core/error.h"
#include "tessera/render/emitters/area_light_table.h"
#include "tessera/render/geometry/accel.h"
#include "tessera/render/geometry/emitter_triangles.h"
#include "tessera/render/integrators/path_tracer.h"

namespace tessera {

Scene::Scene(const PropertyList&) : bvhLayout_(BvhLayout::Fast) {}
Scene::~Scene() = default;

bool Scene::rayIntersect(const Ray3f& ray, Intersection& its) const {
    return accel_->intersect(ray, its);
}
bool Scene::rayOccluded(const Ray3f& ray) const { return accel_->occluded(ray); }

void Scene::addChild(std::shared_ptr<Object> child) {
    switch (child->objectType()) {
        case ObjectType::Mesh: meshes_.push_back(std::static_pointer_cast<Mesh>(child)); break;
        case ObjectType::Emitter: {
            auto e = std::static_pointer_cast<Emitter>(child);
            if (!e->isDelta() && !e->isInfinite())
                throwSceneError(child->sourceLoc(), "emitter \"{}\" must be nested inside a mesh",
                                child->pluginName());
            emitters_.push_back(e);
            break;
        }
        case ObjectType::Camera:
            if (camera_) throwSceneError(child->sourceLoc(), "the scene has more than one camera");
            camera_ = std::static_pointer_cast<Camera>(child);
            break;
        case ObjectType::Integrator:
            if (integrator_)
                throwSceneError(child->sourceLoc(), "the scene has more than one integrator");
            integrator_ = std::static_pointer_cast<Integrator>(child);
            break;
        case ObjectType::Sampler:
            if (sampler_)
                throwSceneError(child->sourceLoc(), "the scene has more than one sampler");
            sampler_ = std::static_pointer_cast<Sampler>(child);
            break;
        default: Object::addChild(child);
    }
}

void Scene::setIntegrator(std::shared_ptr<Integrator> integrator) {
    integrator_ = std::move(integrator);
}

void Scene::activate() {
    if (!integrator_) throwSceneError(loc_, "the scene has no integrator");
    if (!camera_) throwSceneError(loc_, "the scene has no camera");
    if (!sampler_) {
        PropertyList p;
        sampler_ =
            std::static_pointer_cast<Sampler>(ObjectFactory::create("sampler/independent", p));
        sampler_->setIdentity("independent", loc_);
    }

    IntegratorNeeds needs = integrator_->needs();
    // Area lights come from meshes; collect them after the point/infinite ones so the
    // order is stable (scene order within each kind).
    std::vector<std::shared_ptr<Emitter>> all;
    for (auto& m : meshes_) {
        if (m->emitter()) {
            all.push_back(m->emitterPtr());
            // Only a light that will be sampled needs its triangle-area distribution.
            if (needs.emitters) m->buildAreaDistribution();
        }
        if (!needs.shadingNormals) m->dropNormals();
        if (!needs.uvs) m->dropUVs();
    }
    for (auto& e : emitters_) all.push_back(e);
    emitters_ = std::move(all);
    infinite_.clear();
    for (auto& e : emitters_)
        if (e->isInfinite()) infinite_.push_back(e.get());

    if (!traceable_) return;
    // Only the wavefront core samples lights over SIMD lanes.
    if (const PathTracer* pt = integrator_->pathTracer()) {
        if (needs.emitters) areaLights_ = AreaLightTable::build(emitters_);
        if (pt->maxDepth() > 0) emitterTriangles_ = EmitterTriangles::build(meshes_);
    }
    accel_ = std::make_unique<Accel>(bvhLayout_);
    for (auto& m : meshes_) accel_->addMesh(m.get());
    accel_->build();
    integrator_->preprocess(*this);
}

const Emitter* Scene::sampleEmitter(float& u, float& pdf) const {
    size_t n = emitters_.size();
    if (n == 0) {
        pdf = 0;
        return nullptr;
    }
    size_t i = std::min(size_t(u * float(n)), n - 1);
    u = std::min(u * float(n) - float(i), 0x1.fffffep-1f);
    pdf = 1.0f / float(n);
    return emitters_[i].get();
}

Color3f Scene::evalEnvironment(const Ray3f& ray) const {
    Color3f L(0.0f);
    for (const Emitter* e : infinite_) {
        EmitterQueryRecord rec(ray.o);
        rec.wi = ray.d;
        rec.dist = kInfinity;
        L += e->eval(rec);
    }
    return L;
}

std::string Scene::toString() const {
    size_t tris = 0;
    for (auto& m : meshes_) tris += m->triangleCount();
    return fmt::format("scene({} meshes, {} triangles, {} emitters, integrator {})", meshes_.size(),
                       tris, emitters_.size(), integrator_->pluginName());
}

TESSERA_REGISTER_CLASS(Scene, "scene");

}  // namespace tessera
