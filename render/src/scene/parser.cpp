#include "tessera/render/scene/parser.h"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <pugixml.hpp>
#include <set>

#include "tessera/file.h"
#include "tessera/render/core/error.h"
#include "tessera/render/geometry/accel.h"
#include "tessera/render/integrators/integrator.h"
#include "tessera/render/samplers/sampler.h"
#include "tessera/render/scene/resolver.h"
#include "tessera/render/scene/scene.h"

namespace tessera {

namespace {

enum class Tag {
    Object,
    Boolean,
    Integer,
    Float,
    String,
    Point,
    Vector,
    Color,
    Transform,
    Translate,
    Scale,
    Rotate,
    LookAt,
    Matrix,
    Invalid
};

const std::set<std::string> kObjectTags = {"scene",      "mesh",    "bsdf",    "emitter", "camera",
                                           "integrator", "sampler", "rfilter", "test"};

Tag tagOf(const std::string& n) {
    if (kObjectTags.count(n)) return Tag::Object;
    static const std::pair<const char*, Tag> table[] = {
        {"boolean", Tag::Boolean}, {"integer", Tag::Integer},     {"float", Tag::Float},
        {"string", Tag::String},   {"point", Tag::Point},         {"vector", Tag::Vector},
        {"color", Tag::Color},     {"transform", Tag::Transform}, {"translate", Tag::Translate},
        {"scale", Tag::Scale},     {"rotate", Tag::Rotate},       {"lookat", Tag::LookAt},
        {"matrix", Tag::Matrix}};
    for (auto& [k, t] : table)
        if (n == k) return t;
    return Tag::Invalid;
}

ObjectType objectTypeOfTag(const std::string& n) {
    if (n == "scene") return ObjectType::Scene;
    if (n == "mesh") return ObjectType::Mesh;
    if (n == "bsdf") return ObjectType::BSDF;
    if (n == "emitter") return ObjectType::Emitter;
    if (n == "camera") return ObjectType::Camera;
    if (n == "integrator") return ObjectType::Integrator;
    if (n == "sampler") return ObjectType::Sampler;
    if (n == "rfilter") return ObjectType::ReconstructionFilter;
    return ObjectType::Test;
}

class Parser {
public:
    Parser(std::string text, std::string file, std::string baseDir, const ParseOptions& opts)
        : text_(std::move(text)),
          file_(std::move(file)),
          baseDir_(std::move(baseDir)),
          opts_(opts) {
        lineStarts_.push_back(0);
        for (size_t i = 0; i < text_.size(); ++i)
            if (text_[i] == '\n') lineStarts_.push_back(i + 1);
    }

    std::shared_ptr<Object> run() {
        // Nori's files sometimes start with blank lines before <?xml ...?>, which a strict
        // XML parser rejects; the declaration carries nothing we need, so skip leading space.
        size_t start = text_.find_first_not_of(" \t\r\n");
        if (start == std::string::npos) throwSceneError(loc(0), "the file is empty");
        pugi::xml_parse_result res =
            doc_.load_buffer(text_.data() + start, text_.size() - start,
                             pugi::parse_default | pugi::parse_doctype | pugi::parse_declaration);
        if (!res)
            throwSceneError(loc(start + size_t(res.offset)), "XML error: {}", res.description());
        offset_ = start;

        pugi::xml_node root;
        for (pugi::xml_node n = doc_.first_child(); n; n = n.next_sibling()) {
            if (n.type() == pugi::node_doctype)
                throwSceneError(at(n), "DOCTYPE declarations are not allowed in scene files");
            if (n.type() != pugi::node_element) continue;
            if (root) throwSceneError(at(n), "more than one root element");
            root = n;
        }
        if (!root) throwSceneError(loc(start), "no root element");
        std::string rn = root.name();
        if (rn != "scene" && rn != "test")
            throwSceneError(at(root), "the root element must be <scene> or <test>, not <{}>", rn);
        return parseObject(root, 0);
    }

private:
    SourceLoc loc(size_t offset) const {
        auto it = std::upper_bound(lineStarts_.begin(), lineStarts_.end(), offset);
        size_t line = size_t(it - lineStarts_.begin());
        size_t col = offset - lineStarts_[line - 1] + 1;
        return SourceLoc{file_, int(line), int(col)};
    }
    // pugixml's offset_debug() points just past '<'; report the '<' itself.
    SourceLoc at(const pugi::xml_node& n) const {
        ptrdiff_t o = n.offset_debug();
        size_t off = o > 0 ? size_t(o) - 1 + offset_ : offset_;
        return loc(off);
    }

    bool resolutionOverridden() const {
        return opts_.widthOverride > 0 && opts_.heightOverride > 0;
    }

    void checkAttributes(const pugi::xml_node& n, std::initializer_list<const char*> allowed) {
        for (pugi::xml_attribute a = n.first_attribute(); a; a = a.next_attribute()) {
            bool ok = false;
            for (const char* s : allowed) ok |= std::string(a.name()) == s;
            if (!ok)
                throwSceneError(at(n), "<{}> has an unexpected attribute \"{}\"", n.name(),
                                printable(a.name()));
        }
        for (const char* s : allowed)
            if (!n.attribute(s))
                throwSceneError(at(n), "<{}> is missing the attribute \"{}\"", n.name(), s);
    }

    std::vector<float> parseNumbers(const pugi::xml_node& n, const char* attr) {
        std::string s = n.attribute(attr).value();
        for (char& c : s)
            if (c == ',') c = ' ';
        std::vector<float> out;
        const char* p = s.c_str();
        while (true) {
            while (*p && std::isspace(static_cast<unsigned char>(*p))) ++p;
            if (!*p) break;
            char* end = nullptr;
            errno = 0;
            float v = std::strtof(p, &end);
            if (end == p || (*end && !std::isspace(static_cast<unsigned char>(*end)))) {
                const char* e = p;
                while (*e && !std::isspace(static_cast<unsigned char>(*e))) ++e;
                throwSceneError(at(n), "<{}>: \"{}\" is not a number (in {}=\"{}\")", n.name(),
                                printable(std::string(p, e)), attr,
                                printable(n.attribute(attr).value()));
            }
            if (!std::isfinite(v) || errno == ERANGE) {
                if (!std::isfinite(v) || std::abs(v) > 1.0f)
                    throwSceneError(at(n), "<{}>: \"{}\" is not a finite float", n.name(),
                                    std::string(p, static_cast<const char*>(end)));
            }
            out.push_back(v);
            p = end;
        }
        return out;
    }

    float parseFloat(const pugi::xml_node& n, const char* attr) {
        auto v = parseNumbers(n, attr);
        if (v.size() != 1)
            throwSceneError(at(n), "<{}>: expected one number in {}=\"{}\"", n.name(), attr,
                            n.attribute(attr).value());
        return v[0];
    }

    Vec3f parseVec3(const pugi::xml_node& n, const char* attr, bool allowScalar) {
        auto v = parseNumbers(n, attr);
        if (allowScalar && v.size() == 1) return Vec3f(v[0]);
        if (v.size() != 3)
            throwSceneError(at(n), "<{}>: expected three numbers in {}=\"{}\"", n.name(), attr,
                            n.attribute(attr).value());
        return {v[0], v[1], v[2]};
    }

    std::shared_ptr<Object> parseObject(const pugi::xml_node& node, int depth) {
        if (depth > 32) throwSceneError(at(node), "objects are nested too deeply");
        const std::string tag = node.name();
        const std::string type = typeOf(node, tag);
        ObjectType otype = objectTypeOfTag(tag);
        std::string key = std::string(objectTypeName(otype)) + "/" + type;
        if (!ObjectFactory::lookup(key)) {
            auto known = ObjectFactory::names(otype);
            std::string list;
            for (auto& k : known) list += (list.empty() ? "" : ", ") + k;
            throwSceneError(at(node), "unknown {} type \"{}\" (known: {})", tag, printable(type),
                            list);
        }

        PropertyList props;
        props.setObjectLoc(at(node));
        props.setBaseDir(baseDir_);
        std::vector<std::shared_ptr<Object>> children;
        // The sampleCount of an overridden sampler, which its replacement keeps.
        PropertyList replacedSampler;
        for (pugi::xml_node ch = node.first_child(); ch; ch = ch.next_sibling())
            parseChild(ch, otype, tag, depth, props, children, replacedSampler);
        if (otype == ObjectType::Camera && resolutionOverridden()) {
            props.setInteger("width", opts_.widthOverride, at(node));
            props.setInteger("height", opts_.heightOverride, at(node));
        }

        std::shared_ptr<Object> obj;
        try {
            obj = ObjectFactory::create(key, props);
        } catch (const SceneError&) {
            throw;
        } catch (const std::exception& e) {
            throwSceneError(at(node), "cannot create {} \"{}\": {}", tag, type, e.what());
        }
        obj->setIdentity(type, at(node));
        for (const std::string& n : props.unqueried())
            throwSceneError(props.where(n), "property \"{}\" is not used by {} \"{}\" (a typo?)", n,
                            tag, type);

        if (otype == ObjectType::Scene) addOverrides(node, replacedSampler, children);
        activate(node, obj, children);
        return obj;
    }

    // The object's type: "scene" for <scene>, else its type attribute.
    std::string typeOf(const pugi::xml_node& node, const std::string& tag) {
        if (tag == "scene") {
            for (pugi::xml_attribute a = node.first_attribute(); a; a = a.next_attribute())
                if (std::string(a.name()) != "type" && std::string(a.name()) != "version")
                    throwSceneError(at(node), "<scene> has an unexpected attribute \"{}\"",
                                    a.name());
            return "scene";
        }
        checkAttributes(node, {"type"});
        return node.attribute("type").value();
    }

    // Text other than whitespace inside an object is an error.
    void checkNoText(const pugi::xml_node& ch, const std::string& tag) {
        std::string s = ch.value();
        size_t b = s.find_first_not_of(" \t\r\n");
        if (b == std::string::npos) return;
        // Point at the text itself, not at the whitespace that precedes it.
        SourceLoc l =
            ch.type() == pugi::node_pcdata ? loc(offset_ + size_t(ch.offset_debug()) + b) : at(ch);
        size_t e = s.find_last_not_of(" \t\r\n");
        throwSceneError(l, "unexpected text \"{}\" inside <{}>",
                        printable(std::string_view(s).substr(b, e - b + 1)), tag);
    }

    // One child node of an object of type `otype`: a nested object, a property or nothing.
    void parseChild(const pugi::xml_node& ch, ObjectType otype, const std::string& tag, int depth,
                    PropertyList& props, std::vector<std::shared_ptr<Object>>& children,
                    PropertyList& replacedSampler) {
        if (ch.type() == pugi::node_comment || ch.type() == pugi::node_declaration) return;
        if (ch.type() == pugi::node_pcdata || ch.type() == pugi::node_cdata)
            return checkNoText(ch, tag);
        if (ch.type() != pugi::node_element) return;
        std::string cn = ch.name();
        Tag t = tagOf(cn);
        if (t == Tag::Object) {
            // An overridden integrator is not built at all: its type may be one this
            // build does not know, and its parameters belong to it.
            if (otype == ObjectType::Scene && cn == "integrator" &&
                !opts_.integratorOverride.empty())
                return;
            // Likewise an overridden sampler; only its sampleCount is read.
            if (otype == ObjectType::Scene && cn == "sampler" && !opts_.samplerOverride.empty()) {
                for (pugi::xml_node q = ch.child("integer"); q; q = q.next_sibling("integer"))
                    if (std::string(q.attribute("name").value()) == "sampleCount")
                        parseProperty(q, Tag::Integer, replacedSampler);
                return;
            }
            children.push_back(parseObject(ch, depth + 1));
        } else if (t == Tag::Invalid) {
            throwSceneError(at(ch), "unknown tag <{}>", printable(cn));
        } else if (t >= Tag::Translate && t <= Tag::Matrix) {
            throwSceneError(at(ch), "<{}> may appear only inside <transform>", cn);
        } else {
            // An overridden resolution replaces the camera's own width and height.
            if (otype == ObjectType::Camera && resolutionOverridden() && t == Tag::Integer) {
                std::string pn = ch.attribute("name").value();
                if (pn == "width" || pn == "height") return;
            }
            parseProperty(ch, t, props);
        }
    }

    // The scene's integrator and sampler as the options replace them, among its children.
    void addOverrides(const pugi::xml_node& node, const PropertyList& replacedSampler,
                      std::vector<std::shared_ptr<Object>>& children) {
        if (!opts_.integratorOverride.empty()) {
            PropertyList ip;
            std::string ikey = "integrator/" + opts_.integratorOverride;
            if (!ObjectFactory::lookup(ikey))
                throw Error("unknown integrator \"" + opts_.integratorOverride + "\"");
            auto integ = ObjectFactory::create(ikey, ip);
            integ->setIdentity(opts_.integratorOverride, at(node));
            children.push_back(integ);
        }
        if (!opts_.samplerOverride.empty()) {
            PropertyList sp;
            std::string skey = "sampler/" + opts_.samplerOverride;
            if (!ObjectFactory::lookup(skey)) {
                std::string list;
                for (auto& k : ObjectFactory::names(ObjectType::Sampler))
                    list += (list.empty() ? "" : ", ") + k;
                throw Error("unknown sampler \"" + opts_.samplerOverride + "\" (known: " + list +
                            ")");
            }
            if (replacedSampler.has("sampleCount"))
                sp.setInteger("sampleCount", replacedSampler.getInteger("sampleCount"),
                              replacedSampler.where("sampleCount"));
            auto smp = ObjectFactory::create(skey, sp);
            smp->setIdentity(opts_.samplerOverride, at(node));
            children.push_back(smp);
        }
        if (opts_.sampleCountOverride > 0) {
            bool found = false;
            for (auto& c : children)
                if (c->objectType() == ObjectType::Sampler) {
                    static_cast<Sampler*>(c.get())->setSampleCount(opts_.sampleCountOverride);
                    found = true;
                }
            if (!found) {
                PropertyList sp;
                auto s = ObjectFactory::create("sampler/independent", sp);
                s->setIdentity("independent", at(node));
                static_cast<Sampler*>(s.get())->setSampleCount(opts_.sampleCountOverride);
                children.push_back(s);
            }
        }
    }

    // Adds the children to the object, applies the options and activates it.
    void activate(const pugi::xml_node& node, const std::shared_ptr<Object>& obj,
                  const std::vector<std::shared_ptr<Object>>& children) {
        for (const auto& c : children) {
            try {
                obj->addChild(c);
            } catch (const SceneError&) {
                throw;
            } catch (const std::exception& e) {
                throwSceneError(c->sourceLoc(), "{}", e.what());
            }
        }
        if (obj->objectType() == ObjectType::Camera)
            static_cast<Camera*>(obj.get())->setConvention(opts_.cameraConvention);
        if (opts_.compactBvh && obj->objectType() == ObjectType::Scene)
            static_cast<Scene*>(obj.get())->setBvhLayout(BvhLayout::Compact);
        if (opts_.factsOnly && obj->objectType() == ObjectType::Scene)
            static_cast<Scene*>(obj.get())->setTraceable(false);
        try {
            obj->activate();
        } catch (const SceneError&) {
            throw;
        } catch (const std::exception& e) {
            throwSceneError(at(node), "{}", e.what());
        }
    }

    void parseProperty(const pugi::xml_node& n, Tag t, PropertyList& props) {
        SourceLoc l = at(n);
        if (t == Tag::Transform) {
            checkAttributes(n, {"name"});
            props.setTransform(n.attribute("name").value(), parseTransform(n), l);
            return;
        }
        checkAttributes(n, {"name", "value"});
        std::string name = n.attribute("name").value();
        std::string value = n.attribute("value").value();
        if (n.first_child() && n.first_child().type() == pugi::node_element)
            throwSceneError(at(n.first_child()), "<{}> cannot have children", n.name());
        switch (t) {
            case Tag::Boolean:
                if (value == "true")
                    props.setBoolean(name, true, l);
                else if (value == "false")
                    props.setBoolean(name, false, l);
                else
                    throwSceneError(l, "<boolean>: \"{}\" is neither true nor false",
                                    printable(value));
                break;
            case Tag::Integer: {
                char* end = nullptr;
                errno = 0;
                long v = std::strtol(value.c_str(), &end, 10);
                while (end && std::isspace(static_cast<unsigned char>(*end))) ++end;
                if (value.empty() || *end)
                    throwSceneError(l, "<integer>: \"{}\" is not an integer", printable(value));
                if (errno == ERANGE || v > INT32_MAX || v < INT32_MIN)
                    throwSceneError(l, "<integer>: {} is out of range", printable(value));
                props.setInteger(name, int(v), l);
                break;
            }
            case Tag::Float: props.setFloat(name, parseFloat(n, "value"), l); break;
            case Tag::String: props.setString(name, value, l); break;
            case Tag::Point: props.setPoint(name, parseVec3(n, "value", false), l); break;
            case Tag::Vector: props.setVector(name, parseVec3(n, "value", false), l); break;
            case Tag::Color: {
                Vec3f c = parseVec3(n, "value", true);
                props.setColor(name, Color3f(c.x, c.y, c.z), l);
                break;
            }
            default: throwSceneError(l, "unexpected <{}>", n.name());
        }
    }

    Transform parseTransform(const pugi::xml_node& node) {
        Transform acc;
        for (pugi::xml_node ch = node.first_child(); ch; ch = ch.next_sibling()) {
            if (ch.type() == pugi::node_comment) continue;
            if (ch.type() != pugi::node_element) {
                std::string s = ch.value();
                if (s.find_first_not_of(" \t\r\n") != std::string::npos)
                    throwSceneError(at(ch), "unexpected text inside <transform>");
                continue;
            }
            std::string cn = ch.name();
            Tag t = tagOf(cn);
            Transform step;
            switch (t) {
                case Tag::Translate:
                    checkAttributes(ch, {"value"});
                    step = Transform::translate(parseVec3(ch, "value", false));
                    break;
                case Tag::Scale: {
                    checkAttributes(ch, {"value"});
                    Vec3f s = parseVec3(ch, "value", true);
                    if (s.x == 0 || s.y == 0 || s.z == 0)
                        throwSceneError(at(ch), "<scale> with a zero factor is singular");
                    step = Transform::scale(s);
                    break;
                }
                case Tag::Rotate: {
                    checkAttributes(ch, {"axis", "angle"});
                    Vec3f axis = parseVec3(ch, "axis", false);
                    if (squaredNorm(axis) == 0)
                        throwSceneError(at(ch), "<rotate> axis must not be zero");
                    step = Transform::rotate(axis, parseFloat(ch, "angle"));
                    break;
                }
                case Tag::LookAt: {
                    checkAttributes(ch, {"origin", "target", "up"});
                    Vec3f o = parseVec3(ch, "origin", false), ta = parseVec3(ch, "target", false),
                          up = parseVec3(ch, "up", false);
                    if (!Transform::lookAt(o, ta, up, step))
                        throwSceneError(at(ch),
                                        "<lookat> is degenerate (origin equals target, or up is "
                                        "parallel to the view direction)");
                    break;
                }
                case Tag::Matrix: {
                    checkAttributes(ch, {"value"});
                    auto v = parseNumbers(ch, "value");
                    if (v.size() != 16)
                        throwSceneError(at(ch), "<matrix> needs 16 numbers, got {}", v.size());
                    Matrix4f m;
                    for (int i = 0; i < 16; ++i) m.m[i / 4][i % 4] = v[i];
                    if (!Transform::fromMatrix(m, step))
                        throwSceneError(at(ch), "<matrix> is singular");
                    break;
                }
                default:
                    throwSceneError(at(ch), "<{}> is not allowed inside <transform>",
                                    printable(cn));
            }
            // Each step applies after the ones before it (left-multiplies), as in Nori.
            acc = step * acc;
        }
        return acc;
    }

    std::string text_, file_, baseDir_;
    ParseOptions opts_;
    std::vector<size_t> lineStarts_;
    pugi::xml_document doc_;
    size_t offset_ = 0;
};

std::string readSceneFile(const std::string& path) {
    std::optional<std::string> text = readWholeFile(path);
    if (!text) throw SceneError(SourceLoc{path, 0, 0}, "cannot open scene file");
    return std::move(*text);
}

std::string parentDir(const std::string& path) {
    std::filesystem::path p = std::filesystem::absolute(path).parent_path();
    return p.string();
}

}  // namespace

std::shared_ptr<Object> loadSceneString(const std::string& xml, const std::string& name,
                                        const std::string& baseDir, const ParseOptions& opts) {
    return Parser(xml, name, baseDir, opts).run();
}

std::shared_ptr<Object> loadSceneFile(const std::string& path, const ParseOptions& opts) {
    return loadSceneString(readSceneFile(path), path, parentDir(path), opts);
}

std::shared_ptr<Scene> loadScene(const std::string& path, const ParseOptions& opts) {
    auto obj = loadSceneFile(path, opts);
    if (obj->objectType() != ObjectType::Scene)
        throw SceneError(obj->sourceLoc(), "expected a <scene> root, found <" +
                                               std::string(objectTypeName(obj->objectType())) +
                                               ">; use `tessera test` for test files");
    return std::static_pointer_cast<Scene>(obj);
}

std::vector<std::string> listReferencedFiles(const std::string& path) {
    std::string text = readSceneFile(path);
    size_t start = text.find_first_not_of(" \t\r\n");
    pugi::xml_document doc;
    if (start == std::string::npos || !doc.load_buffer(text.data() + start, text.size() - start))
        throw SceneError(SourceLoc{path, 0, 0}, "not a valid XML file");
    PropertyList base;
    base.setBaseDir(parentDir(path));
    std::vector<std::string> out;
    std::set<std::string> seen;
    for (pugi::xpath_node xn : doc.select_nodes("//string[@name='filename']")) {
        std::string f = resolveScenePath(base, xn.node().attribute("value").value());
        if (seen.insert(f).second) out.push_back(f);
    }
    return out;
}

}  // namespace tessera
