// Base of every scene plugin, and the registry that maps XML names to classes.
//
// A plugin is one .cpp file that defines a class deriving from one of the interfaces
// (BSDF, Emitter, Integrator, ...) and ends with
//     TESSERA_REGISTER_CLASS(MyClass, "xml-name");
// The renderer library is linked whole, so that registration needs nothing else.
#pragma once

#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "tessera/render/scene/proplist.h"

namespace tessera {

enum class ObjectType {
    Scene,
    Mesh,
    BSDF,
    Emitter,
    Camera,
    Integrator,
    Sampler,
    ReconstructionFilter,
    Test,
};

const char* objectTypeName(ObjectType t);

class Object {
public:
    virtual ~Object() = default;
    virtual ObjectType objectType() const = 0;
    // Called once per nested child object, in document order.
    virtual void addChild(std::shared_ptr<Object> child);
    // Called after all children were added; final validation and precomputation.
    virtual void activate() {}
    virtual std::string toString() const { return pluginName_; }

    const std::string& pluginName() const { return pluginName_; }
    const SourceLoc& sourceLoc() const { return loc_; }
    void setIdentity(const std::string& name, const SourceLoc& loc) {
        pluginName_ = name;
        loc_ = loc;
    }

protected:
    std::string pluginName_;
    SourceLoc loc_;
};

class ObjectFactory {
public:
    using Constructor = std::function<std::shared_ptr<Object>(const PropertyList&)>;
    struct Entry {
        ObjectType type;
        Constructor ctor;
    };
    static void registerClass(const std::string& name, ObjectType type, Constructor ctor);
    // The object type of a registered plugin ("kind/name"), or nothing if none is registered.
    static std::optional<ObjectType> lookup(const std::string& name);
    static std::shared_ptr<Object> create(const std::string& name, const PropertyList& props);
    static std::vector<std::string> names(ObjectType type);

private:
    static std::map<std::string, Entry>& registry();
};

namespace detail {
template <typename T>
struct Registrar {
    Registrar(const char* name) {
        ObjectFactory::registerClass(name, T::kObjectType, [](const PropertyList& p) {
            return std::static_pointer_cast<Object>(std::make_shared<T>(p));
        });
    }
};
}  // namespace detail

#define TESSERA_REGISTER_CLASS(cls, name) \
    static const ::tessera::detail::Registrar<cls> tessera_registrar_##cls(name)

}  // namespace tessera
