// What workers render per second on one unit, learnt from the units they return: the
// scheduler sizes the passes of a new job so that its units last about as long as asked.
// Kept per key (scene digest + integrator) and over all scenes under "", as decayed sums of
// the samples and seconds of recent units, so that a worker's first unit (which also loaded
// the scene) and a changed farm fade out.
#pragma once

#include <cmath>
#include <initializer_list>
#include <map>
#include <string>

namespace tessera::coord {

class UnitRates {
public:
    // A unit of `samples` samples took `seconds`; counted under `key` and under "".
    void note(const std::string& key, double samples, double seconds) {
        if (!(seconds > 0) || !std::isfinite(seconds) || !(samples >= 0)) return;
        if (rates_.size() > kMaxKeys) rates_.clear();  // scenes come and go; relearnt
        for (const std::string* k : {&key, &kAll}) {
            Rate& r = rates_[*k];
            r.samples = r.samples * kKeep + samples;
            r.seconds = r.seconds * kKeep + seconds;
        }
    }
    // Samples per second under `key`, else over all scenes; 0: nothing measured yet.
    double rate(const std::string& key) const {
        for (const std::string* k : {&key, &kAll})
            if (auto r = rates_.find(*k); r != rates_.end() && r->second.seconds > 0)
                return r->second.samples / r->second.seconds;
        return 0;
    }
    size_t size() const { return rates_.size(); }

    static constexpr double kKeep = 0.95;  // the latest ~20 units count
    static constexpr size_t kMaxKeys = 10000;

private:
    struct Rate {
        double samples = 0, seconds = 0;
    };
    inline static const std::string kAll;
    std::map<std::string, Rate> rates_;
};

}  // namespace tessera::coord
