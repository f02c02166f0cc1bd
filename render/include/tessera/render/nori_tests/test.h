// Nori's <test> roots (`ttest`, `chi2test`): statistical checks of BSDFs and whole scenes,
// run by `tessera test FILE.xml`.
#pragma once

#include <cstdint>
#include <cstdio>

#include "tessera/render/scene/object.h"

namespace tessera {

struct TestRunOptions {
    uint64_t seed = 0;  // seed of every random number the test draws
};

class Test : public Object {
public:
    static constexpr ObjectType kObjectType = ObjectType::Test;
    ObjectType objectType() const override { return kObjectType; }

    // Runs every case, printing each with its statistic and p-value to `out`; true when all
    // cases pass. Runs in parallel on the calling thread's TBB arena.
    virtual bool run(const TestRunOptions& opts, std::FILE* out) const = 0;
};

}  // namespace tessera
