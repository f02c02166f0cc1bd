#include "tessera/render/scene/object.h"

#include "tessera/render/core/error.h"

namespace tessera {

const char* objectTypeName(ObjectType t) {
    switch (t) {
        case ObjectType::Scene: return "scene";
        case ObjectType::Mesh: return "mesh";
        case ObjectType::BSDF: return "bsdf";
        case ObjectType::Emitter: return "emitter";
        case ObjectType::Camera: return "camera";
        case ObjectType::Integrator: return "integrator";
        case ObjectType::Sampler: return "sampler";
        case ObjectType::ReconstructionFilter: return "rfilter";
        case ObjectType::Test: return "test";
    }
    return "?";
}

void Object::addChild(std::shared_ptr<Object> child) {
    throwSceneError(child->sourceLoc(), "a {} cannot be nested inside a {} (\"{}\")",
                    objectTypeName(child->objectType()), objectTypeName(objectType()), pluginName_);
}

std::map<std::string, ObjectFactory::Entry>& ObjectFactory::registry() {
    static std::map<std::string, Entry> r;
    return r;
}

void ObjectFactory::registerClass(const std::string& name, ObjectType type, Constructor ctor) {
    // Two plugins of different kinds may share a name (Nori's "scene" test vs scene):
    // key by kind and name.
    registry()[std::string(objectTypeName(type)) + "/" + name] = Entry{type, std::move(ctor)};
}

std::optional<ObjectType> ObjectFactory::lookup(const std::string& key) {
    auto it = registry().find(key);
    if (it == registry().end()) return std::nullopt;
    return it->second.type;
}

std::shared_ptr<Object> ObjectFactory::create(const std::string& key, const PropertyList& p) {
    auto it = registry().find(key);
    if (it == registry().end()) throwSceneError(p.objectLoc(), "unknown plugin \"{}\"", key);
    return it->second.ctor(p);
}

std::vector<std::string> ObjectFactory::names(ObjectType type) {
    std::vector<std::string> r;
    std::string prefix = std::string(objectTypeName(type)) + "/";
    for (auto& [k, e] : registry())
        if (k.rfind(prefix, 0) == 0) r.push_back(k.substr(prefix.size()));
    return r;
}

}  // namespace tessera
