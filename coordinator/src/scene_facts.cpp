// The filter of a job's scene file, read by the coordinator (scene_facts.h). It reads what the
// renderer's parser (render/src/scene/parser.cpp) and its filters (render/src/filters) read for
// the camera's filter, the same way: the same XML reader and options, the same number syntax,
// the same parameters and defaults (filter_shape.h).
#include "scene_facts.h"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <map>
#include <pugixml.hpp>
#include <vector>

#include "tessera/error.h"

namespace tessera::coord {

namespace {

// One float in an attribute, as the renderer's parser reads it: strtof, commas as spaces,
// finite (an underflow to a tiny value is accepted).
bool parseOneFloat(std::string s, float* out, std::string* why) {
    const std::string shown = tessera::printable(s);
    std::replace(s.begin(), s.end(), ',', ' ');
    std::vector<float> values;
    const char* p = s.c_str();
    auto space = [](char c) { return std::isspace(static_cast<unsigned char>(c)) != 0; };
    while (true) {
        while (*p && space(*p)) ++p;
        if (!*p) break;
        char* end = nullptr;
        errno = 0;
        const float v = std::strtof(p, &end);
        if (end == p || (*end && !space(*end))) {
            const char* e = p;
            while (*e && !space(*e)) ++e;
            *why = fmt::format("\"{}\" is not a number (in value=\"{}\")",
                               tessera::printable(std::string_view(p, size_t(e - p))), shown);
            return false;
        }
        if (!std::isfinite(v) || (errno == ERANGE && std::abs(v) > 1.0f)) {
            *why = fmt::format("\"{}\" is not a finite float",
                               tessera::printable(std::string_view(p, size_t(end - p))));
            return false;
        }
        values.push_back(v);
        p = end;
    }
    if (values.size() != 1) {
        *why = fmt::format("expected one number in value=\"{}\"", shown);
        return false;
    }
    *out = values[0];
    return true;
}

class FilterReader {
public:
    FilterReader(std::string_view xml, const std::string& file) : xml_(xml), file_(file) {}

    std::string read(FilterShape* out) {
        pugi::xml_node root;
        if (std::string bad = open(&root); !bad.empty()) return bad;
        // A second camera or rfilter fails every worker's parse, with its line: the first
        // one's facts do no harm meanwhile.
        *out = cameraDefaultFilter();
        const pugi::xml_node rfilter = root.child("camera").child("rfilter");
        return rfilter ? readFilter(rfilter, out) : std::string();
    }

    // The root <scene>'s <integrator>: its type and its <integer> and <float> parameters (the
    // renderer's number syntax: one finite number; integers as whole numbers).
    std::string readIntegrator(SceneIntegrator* out) {
        pugi::xml_node root;
        if (std::string bad = open(&root); !bad.empty()) return bad;
        const pugi::xml_node in = root.child("integrator");
        if (!in) return {};
        out->type = in.attribute("type").value();
        out->line = lineOf(in);
        std::map<std::string, pugi::xml_node> set;
        for (pugi::xml_node p = in.first_child(); p; p = p.next_sibling()) {
            const std::string_view tag = p.name();
            if (p.type() != pugi::node_element || (tag != "integer" && tag != "float")) continue;
            const std::string name = p.attribute("name").value();
            if (auto it = set.find(name); it != set.end())
                return at(p) + fmt::format("property \"{}\" is set twice (first at line {})",
                                           tessera::printable(name), lineOf(it->second));
            set.emplace(name, p);
            float v = 0;
            std::string why;
            if (!parseOneFloat(p.attribute("value").value(), &v, &why))
                return at(p) + fmt::format("<{}>: ", tag) + why;
            if (tag == "integer" && v != std::floor(v))
                return at(p) + fmt::format("<integer>: \"{}\" is not a whole number",
                                           tessera::printable(p.attribute("value").value()));
            out->numbers.push_back({name, double(v), lineOf(p)});
        }
        return {};
    }

private:
    // Parses the file; *root is its <scene>.
    std::string open(pugi::xml_node* rootOut) {
        // As the renderer: blank lines before <?xml ...?> are skipped, not an error.
        start_ = xml_.find_first_not_of(" \t\r\n");
        if (start_ == std::string_view::npos) return where(0) + "the file is empty";
        const pugi::xml_parse_result res =
            doc_.load_buffer(xml_.data() + start_, xml_.size() - start_,
                             pugi::parse_default | pugi::parse_doctype | pugi::parse_declaration);
        if (!res) return where(start_ + size_t(res.offset)) + "XML error: " + res.description();
        pugi::xml_node root;
        for (pugi::xml_node n = doc_.first_child(); n; n = n.next_sibling()) {
            if (n.type() != pugi::node_element) continue;
            if (root) return at(n) + "more than one root element";
            root = n;
        }
        if (!root) return where(start_) + "no root element";
        if (std::string_view(root.name()) != "scene")
            return at(root) + fmt::format("the root element must be <scene>, not <{}>",
                                          tessera::printable(root.name()));
        *rootOut = root;
        return {};
    }

    std::string readFilter(const pugi::xml_node& rf, FilterShape* out) {
        const pugi::xml_attribute type = rf.attribute("type");
        if (!type) return at(rf) + "<rfilter> is missing the attribute \"type\"";
        const std::optional<FilterType> t = filterTypeNamed(type.value());
        if (!t)
            return at(rf) + fmt::format("unknown rfilter type \"{}\" (known: {})",
                                        tessera::printable(type.value()), filterTypeNames());
        FilterShape s = defaultFilterShape(*t);
        std::map<std::string, pugi::xml_node> set;
        for (pugi::xml_node p = rf.first_child(); p; p = p.next_sibling()) {
            if (p.type() != pugi::node_element) continue;
            const std::string name = p.attribute("name").value();
            if (name == kFilterImportance) {
                if (std::string bad = readImportance(p, set, &s.importance); !bad.empty())
                    return bad;
                continue;
            }
            float* field = filterParameter(s, name);
            // What the filter does not use is the workers' parse to report.
            if (!field) continue;
            if (std::string bad = checkProperty(p, name, "float", set); !bad.empty()) return bad;
            std::string why;
            if (!parseOneFloat(p.attribute("value").value(), field, &why))
                return at(p) + "<float>: " + why;
            set.emplace(name, p);
        }
        if (std::optional<FilterProblem> bad = filterProblem(s)) {
            auto it = set.find(bad->parameter);
            return at(it != set.end() ? it->second : rf) +
                   fmt::format("property \"{}\": {}", bad->parameter, bad->message);
        }
        *out = s;
        return {};
    }

    // What is wrong with property `p` named `name` before its value is read: another tag
    // than `type`, or a second setting.
    std::string checkProperty(const pugi::xml_node& p, const std::string& name, const char* type,
                              const std::map<std::string, pugi::xml_node>& set) const {
        if (std::string_view(p.name()) != type)
            return at(p) + fmt::format("property \"{}\" has type {}, but {} was expected", name,
                                       tessera::printable(p.name()), type);
        if (auto it = set.find(name); it != set.end())
            return at(p) + fmt::format("property \"{}\" is set twice (first at line {})", name,
                                       lineOf(it->second));
        return {};
    }

    // <boolean name="importance" value="true|false"/>, as the renderer's parser reads it.
    std::string readImportance(const pugi::xml_node& p, std::map<std::string, pugi::xml_node>& set,
                               bool* out) {
        const std::string name = kFilterImportance;
        if (std::string bad = checkProperty(p, name, "boolean", set); !bad.empty()) return bad;
        const std::string_view v = p.attribute("value").value();
        if (v != "true" && v != "false")
            return at(p) + fmt::format("<boolean>: \"{}\" is neither true nor false",
                                       tessera::printable(std::string(v)));
        *out = v == "true";
        set.emplace(name, p);
        return {};
    }

    // pugixml's offset_debug() points just past '<'.
    size_t offsetOf(const pugi::xml_node& n) const {
        const ptrdiff_t o = n.offset_debug();
        return o > 0 ? size_t(o) - 1 + start_ : start_;
    }
    int lineOf(size_t offset) const {
        const std::string_view before = xml_.substr(0, std::min(offset, xml_.size()));
        return 1 + int(std::count(before.begin(), before.end(), '\n'));
    }
    int lineOf(const pugi::xml_node& n) const { return lineOf(offsetOf(n)); }
    std::string where(size_t offset) const { return fmt::format("{}:{}: ", file_, lineOf(offset)); }
    std::string at(const pugi::xml_node& n) const { return where(offsetOf(n)); }

    std::string_view xml_;
    const std::string& file_;
    size_t start_ = 0;
    pugi::xml_document doc_;
};

}  // namespace

std::string readSceneFilter(std::string_view xml, const std::string& file, FilterShape* out) {
    return FilterReader(xml, file).read(out);
}

std::string readSceneIntegrator(std::string_view xml, const std::string& file,
                                SceneIntegrator* out) {
    *out = SceneIntegrator();
    return FilterReader(xml, file).readIntegrator(out);
}

v1::FilterFacts filterFactsOf(const FilterShape& s) {
    const FilterBounds b = filterBounds(s);
    v1::FilterFacts f;
    f.set_border(b.border);
    f.set_weight_min(b.weightMin);
    f.set_weight_max(b.weightMax);
    f.set_importance(b.importance);
    return f;
}

}  // namespace tessera::coord
