#include "tessera/render/scene/proplist.h"

namespace tessera {

const char* kindName(PropertyList::Kind k) {
    switch (k) {
        case PropertyList::Kind::Boolean: return "boolean";
        case PropertyList::Kind::Integer: return "integer";
        case PropertyList::Kind::Float: return "float";
        case PropertyList::Kind::String: return "string";
        case PropertyList::Kind::Point: return "point";
        case PropertyList::Kind::Vector: return "vector";
        case PropertyList::Kind::Color: return "color";
        case PropertyList::Kind::Transform: return "transform";
    }
    return "?";
}

void PropertyList::set(const std::string& n, Kind k, Value v, const SourceLoc& l) {
    auto it = props_.find(n);
    if (it != props_.end())
        throwSceneError(l, "property \"{}\" is set twice (first at line {})", n,
                        it->second.loc.line);
    props_.emplace(n, Entry{k, std::move(v), l});
}

void PropertyList::setBoolean(const std::string& n, bool v, const SourceLoc& l) {
    set(n, Kind::Boolean, v, l);
}
void PropertyList::setInteger(const std::string& n, int v, const SourceLoc& l) {
    set(n, Kind::Integer, v, l);
}
void PropertyList::setFloat(const std::string& n, float v, const SourceLoc& l) {
    set(n, Kind::Float, v, l);
}
void PropertyList::setString(const std::string& n, const std::string& v, const SourceLoc& l) {
    set(n, Kind::String, v, l);
}
void PropertyList::setPoint(const std::string& n, const Point3f& v, const SourceLoc& l) {
    set(n, Kind::Point, v, l);
}
void PropertyList::setVector(const std::string& n, const Vector3f& v, const SourceLoc& l) {
    set(n, Kind::Vector, v, l);
}
void PropertyList::setColor(const std::string& n, const Color3f& v, const SourceLoc& l) {
    set(n, Kind::Color, v, l);
}
void PropertyList::setTransform(const std::string& n, const Transform& v, const SourceLoc& l) {
    set(n, Kind::Transform, v, l);
}

const PropertyList::Entry* PropertyList::find(const std::string& n, Kind k) const {
    auto it = props_.find(n);
    if (it == props_.end()) return nullptr;
    it->second.queried = true;
    if (it->second.kind != k) {
        // A float written where an integer is expected (or the reverse) is a type error in
        // Nori; keep it one, but say what was expected.
        throwSceneError(it->second.loc, "property \"{}\" has type {}, but {} was expected", n,
                        kindName(it->second.kind), kindName(k));
    }
    return &it->second;
}

SourceLoc PropertyList::where(const std::string& n) const {
    auto it = props_.find(n);
    return it == props_.end() ? objectLoc_ : it->second.loc;
}

void PropertyList::fail(const std::string& n, const std::string& msg) const {
    throw SceneError(where(n), "property \"" + n + "\": " + msg);
}

std::vector<std::string> PropertyList::unqueried() const {
    std::vector<std::string> r;
    for (auto& [k, e] : props_)
        if (!e.queried) r.push_back(k);
    return r;
}

#define TESSERA_PROP_GETTERS(Name, KindV, Type, Param)                         \
    Type PropertyList::get##Name(const std::string& n) const {                 \
        const Entry* e = find(n, Kind::KindV);                                 \
        if (!e)                                                                \
            throwSceneError(objectLoc_, "missing required {} property \"{}\"", \
                            kindName(Kind::KindV), n);                         \
        return std::get<Type>(e->value);                                       \
    }                                                                          \
    Type PropertyList::get##Name(const std::string& n, Param def) const {      \
        const Entry* e = find(n, Kind::KindV);                                 \
        return e ? std::get<Type>(e->value) : def;                             \
    }

TESSERA_PROP_GETTERS(Boolean, Boolean, bool, bool)
TESSERA_PROP_GETTERS(Integer, Integer, int, int)
TESSERA_PROP_GETTERS(Float, Float, float, float)
TESSERA_PROP_GETTERS(String, String, std::string, const std::string&)
TESSERA_PROP_GETTERS(Point, Point, Point3f, const Point3f&)
TESSERA_PROP_GETTERS(Vector, Vector, Vector3f, const Vector3f&)
TESSERA_PROP_GETTERS(Color, Color, Color3f, const Color3f&)
TESSERA_PROP_GETTERS(Transform, Transform, Transform, const Transform&)

#undef TESSERA_PROP_GETTERS

}  // namespace tessera
