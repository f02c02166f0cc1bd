// The SIMD tests' loop over instruction sets: a kernel's lanes are checked against its scalar
// code once per Highway target this build compiles that the CPU running the test supports.
#pragma once

#include <gtest/gtest.h>
#include <hwy/targets.h>

#include <cstdint>
#include <string>
#include <vector>

namespace tessera::testing {

// Calls check(name) with dispatch forced to each such target in turn (Highway's scalar
// fallback, which the kernels decline, aside), until a check fails fatally; then restores the
// CPU's own choice. Returns the targets' names, comma-separated.
template <class Check>
std::string forEachSimdTarget(Check&& check) {
    std::string names;
    for (int64_t target : hwy::SupportedAndGeneratedTargets()) {
        if (target == HWY_SCALAR) continue;
        hwy::SetSupportedTargetsForTest(target);
        names += std::string(names.empty() ? "" : ", ") + hwy::TargetName(target);
        check(hwy::TargetName(target));
        if (::testing::Test::HasFatalFailure()) break;
    }
    hwy::SetSupportedTargetsForTest(0);
    return names;
}

// A lanes struct (AreaLightLanes, HitLanes, ...) of n lanes over the test's arrays, one per
// quantity: the inputs `in`, and the outputs `out`, made m zeros each.
template <class L>
L bindLanes(std::vector<std::vector<float>>& in, std::vector<std::vector<float>>& out, size_t n,
            size_t m) {
    L l;
    l.n = uint32_t(n);
    for (int q = 0; q < L::kIns; ++q) l.in[q] = in[size_t(q)].data();
    out.resize(L::kOuts);
    for (int q = 0; q < L::kOuts; ++q) {
        out[size_t(q)].assign(m, 0.0f);
        l.out[q] = out[size_t(q)].data();
    }
    return l;
}

}  // namespace tessera::testing
