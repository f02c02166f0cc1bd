// Named, typed parameters of one scene object, as written in the XML. Each lookup marks the
// property as used; after an object is built, any property nobody looked up is reported as an
// error with its line (a typo must not silently fall back to a default).
#pragma once

#include <map>
#include <string>
#include <variant>
#include <vector>

#include "tessera/render/core/error.h"
#include "tessera/render/core/transform.h"
#include "tessera/render/core/vector.h"

namespace tessera {

class PropertyList {
public:
    using Value = std::variant<bool, int, float, std::string, Point3f, Color3f, Transform>;
    enum class Kind { Boolean, Integer, Float, String, Point, Vector, Color, Transform };

    void setBoolean(const std::string& n, bool v, const SourceLoc& l = {});
    void setInteger(const std::string& n, int v, const SourceLoc& l = {});
    void setFloat(const std::string& n, float v, const SourceLoc& l = {});
    void setString(const std::string& n, const std::string& v, const SourceLoc& l = {});
    void setPoint(const std::string& n, const Point3f& v, const SourceLoc& l = {});
    void setVector(const std::string& n, const Vector3f& v, const SourceLoc& l = {});
    void setColor(const std::string& n, const Color3f& v, const SourceLoc& l = {});
    void setTransform(const std::string& n, const Transform& v, const SourceLoc& l = {});

    bool getBoolean(const std::string& n) const;
    bool getBoolean(const std::string& n, bool def) const;
    int getInteger(const std::string& n) const;
    int getInteger(const std::string& n, int def) const;
    float getFloat(const std::string& n) const;
    float getFloat(const std::string& n, float def) const;
    std::string getString(const std::string& n) const;
    std::string getString(const std::string& n, const std::string& def) const;
    Point3f getPoint(const std::string& n) const;
    Point3f getPoint(const std::string& n, const Point3f& def) const;
    Vector3f getVector(const std::string& n) const;
    Vector3f getVector(const std::string& n, const Vector3f& def) const;
    Color3f getColor(const std::string& n) const;
    Color3f getColor(const std::string& n, const Color3f& def) const;
    Transform getTransform(const std::string& n) const;
    Transform getTransform(const std::string& n, const Transform& def) const;

    bool has(const std::string& n) const { return props_.count(n) != 0; }
    // Where the property (or, absent that, the owning object) was written.
    SourceLoc where(const std::string& n) const;
    void setObjectLoc(const SourceLoc& l) { objectLoc_ = l; }
    // Folder of the scene file, against which relative file names are resolved.
    void setBaseDir(const std::string& d) { baseDir_ = d; }
    const std::string& baseDir() const { return baseDir_; }
    const SourceLoc& objectLoc() const { return objectLoc_; }

    // Properties set in the file that no lookup asked for.
    std::vector<std::string> unqueried() const;

    // Throws a SceneError at the property's line: for range checks in plugins.
    [[noreturn]] void fail(const std::string& n, const std::string& msg) const;

private:
    struct Entry {
        Kind kind;
        Value value;
        SourceLoc loc;
        mutable bool queried = false;
    };
    void set(const std::string& n, Kind k, Value v, const SourceLoc& l);
    const Entry* find(const std::string& n, Kind k) const;
    std::map<std::string, Entry> props_;
    SourceLoc objectLoc_;
    std::string baseDir_;
};

const char* kindName(PropertyList::Kind k);

}  // namespace tessera
