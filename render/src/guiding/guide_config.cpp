#include "tessera/render/guiding/guide_config.h"

#include <algorithm>
#include <cmath>
#include <iterator>
#include <limits>

namespace tessera {

namespace guide_config {

// The float a scene's <float> would hold for `v` (out of range: infinite).
float asFloat(double v) {
    if (std::isnan(v)) return std::numeric_limits<float>::quiet_NaN();
    if (std::abs(v) > double(std::numeric_limits<float>::max()))
        return v > 0 ? std::numeric_limits<float>::infinity()
                     : -std::numeric_limits<float>::infinity();
    return float(v);
}

bool isInt(double v) {
    return std::isfinite(v) && v == std::trunc(v) && v >= double(std::numeric_limits<int>::min()) &&
           v <= double(std::numeric_limits<int>::max());
}

// What is wrong with `value` for `name` (empty: nothing), and its value if it is not.
std::string refuse(std::string_view name, bool integer, double value, GuideConfig& c) {
    if (integer && !isInt(value)) return "must be an integer";
    const float f = asFloat(value);
    const int i = integer ? int(value) : 0;
    if (name == "trainingSpp") {
        if (i < 1) return "must be at least 1";
        c.trainingSpp = i;
    } else if (name == "trainingBudget") {
        if (!(f >= 0 && f <= 64)) return "must be between 0 and 64";
        c.trainingBudget = f;
    } else if (name == "spatialThreshold") {
        if (!(f >= 1)) return "must be at least 1";
        c.params.spatialThreshold = f;
    } else if (name == "directionalThreshold") {
        if (!(f > 0 && f < 1)) return "must be between 0 and 1 (exclusive)";
        c.params.directionalThreshold = f;
    } else if (name == "minGain") {
        if (!(f >= 0 && f < 1)) return "must be at least 0 and below 1";
        c.minGain = f;
    } else {  // guideKiB
        if (i < 64) return "must be at least 64";
        c.params.maxBytes = size_t(i) << 10;
    }
    return {};
}

}  // namespace guide_config

std::vector<uint64_t> trainingSchedule(const GuideConfig& c, uint64_t imageSpp) {
    std::vector<uint64_t> s;
    const double cap = double(c.trainingBudget) * double(imageSpp);
    double used = 0;
    for (uint64_t n = uint64_t(std::max(c.trainingSpp, 1)); used + double(n) <= cap; n *= 2) {
        s.push_back(n);
        used += double(n);
        if (n > std::numeric_limits<uint64_t>::max() / 2) break;
    }
    return s;
}

bool keepsGuide(const GuideConfig& c, size_t k, size_t planned, double momentRatio) {
    const bool judged = k >= kFirstJudged || (k >= 1 && k + 1 == planned);
    if (!judged || c.minGain <= 0) return true;
    // No leaf saw enough guided vertices to learn a fraction: nothing to judge by yet.
    if (momentRatio < 0) return true;
    return 1 - momentRatio >= double(c.minGain);
}

bool setGuideParameter(GuideConfig& c, std::string_view name, double value, std::string* why) {
    const GuideParameter* p = std::find_if(std::begin(kGuideParameters), std::end(kGuideParameters),
                                           [&](const GuideParameter& q) { return name == q.name; });
    if (p == std::end(kGuideParameters)) return false;
    GuideConfig changed = c;
    std::string wrong = guide_config::refuse(name, p->integer, value, changed);
    if (wrong.empty()) c = changed;
    if (why) *why = std::move(wrong);
    return true;
}

}  // namespace tessera
