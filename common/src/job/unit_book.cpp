#include "tessera/job/unit_book.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "tessera/error.h"

namespace tessera::job {

std::vector<SampleRange> passesOf(const UnitLayout& l) {
    if (l.earlierSpp.empty() || l.passSpp == 0) return makePasses(l.spp, l.passSpp);
    std::vector<SampleRange> passes;
    uint64_t from = 0;
    auto cut = [&](uint64_t to) {
        for (; from < to; from = std::min(to, from + l.passSpp))
            passes.push_back({from, std::min(to, from + l.passSpp)});
    };
    for (uint64_t to : l.earlierSpp) cut(std::min(to, l.spp));
    cut(l.spp);
    return passes;
}

UnitBook::UnitBook(const UnitLayout& l, uint64_t maxUnits) : layout_(l) {
    if (l.tileSize <= 0) throwError("bad tile size {}", l.tileSize);
    if (l.width <= 0 || l.height <= 0) throwError("bad image size {}x{}", l.width, l.height);
    auto per = [&](int64_t n) { return uint64_t((n + l.tileSize - 1) / l.tileSize); };
    const uint64_t tileCount = per(l.width) * per(l.height);
    if (tileCount > maxUnits)
        throwError("the job would have {} tiles (limit {} units): use larger tiles", tileCount,
                   maxUnits);
    if (l.spp == 0) throwError("the sample count must be positive");
    passes_ = passesOf(l);
    const uint64_t nUnits = tileCount * passes_.size();
    if (nUnits > maxUnits)
        throwError("the job would have {} units (limit {}): use larger tiles or passes", nUnits,
                   maxUnits);
    tiles_ = makeTiles(int(l.width), int(l.height), int(l.tileSize));
    units_.assign(nUnits, Unit{});
    passDone_.assign(passes_.size(), 0);
    const auto nTiles = uint32_t(tiles_.size()), nPasses = uint32_t(passes_.size());
    adaptive_ = l.adaptive;
    // Below two passes a tile has no error estimate; four make it trustworthy (the estimate
    // is validated from four passes on, see tests/convergence).
    minPasses_ = std::min(nPasses, l.minPasses ? std::max(2u, l.minPasses) : 4u);
    if (adaptive_) {
        tileScheduled_.assign(nTiles, 0);
        tileMerged_.assign(nTiles, 0);
        tileError_.assign(nTiles, INFINITY);
        tileReliable_.assign(nTiles, 0);
    }
}

uint64_t UnitBook::sppMin() const {
    if (!adaptive_) return sppReached();
    uint64_t m = std::numeric_limits<uint64_t>::max();
    for (uint32_t n : tileMerged_) m = std::min<uint64_t>(m, n ? passes_[n - 1].end : 0);
    return tileMerged_.empty() ? 0 : m;
}

uint64_t UnitBook::sppMax() const {
    uint64_t m = sppReached();
    for (uint32_t n : tileMerged_) m = std::max<uint64_t>(m, n ? passes_[n - 1].end : 0);
    return m;
}

uint64_t UnitBook::tileSpp(uint32_t t, uint32_t* passes) const {
    uint64_t spp = 0;
    uint32_t n = 0;
    for (uint32_t p = 0; p < passCount(); ++p) {
        if (units_[index({t, p})].state != UnitState::Done) continue;
        spp += passes_[p].count();
        ++n;
    }
    if (passes) *passes = n;
    return spp;
}

bool UnitBook::scheduled(uint32_t u) const {
    if (!adaptive_ || tileScheduled_.size() != tiles_.size()) return true;
    const UnitId i = id(u);
    return i.pass < tileScheduled_[i.tile];
}

void UnitBook::scheduleInitial() {
    const uint32_t initial = adaptive_ ? minPasses_ : passCount();
    if (adaptive_) tileScheduled_.assign(tileCount(), initial);
    for (uint32_t u = 0; u < initial * tileCount(); ++u) queue(u, 0.0);
}

void UnitBook::restart() {
    *this = UnitBook(layout_, std::numeric_limits<uint64_t>::max());
    scheduleInitial();
}

void UnitBook::extend(const UnitLayout& l, uint64_t maxUnits) {
    std::vector<SampleRange> passes = passesOf(l);
    const bool continues =
        l.width == layout_.width && l.height == layout_.height && l.tileSize == layout_.tileSize &&
        l.adaptive == layout_.adaptive && passes.size() >= passes_.size() &&
        std::equal(passes_.begin(), passes_.end(), passes.begin(),
                   [](auto& a, auto& b) { return a.begin == b.begin && a.end == b.end; });
    if (!continues) throwError("the new passes do not continue the job's");
    const uint64_t nUnits = uint64_t(tiles_.size()) * passes.size();
    if (nUnits > maxUnits)
        throwError("the job would have {} units (limit {}): extend it by less", nUnits, maxUnits);
    const uint32_t before = uint32_t(units_.size());
    layout_ = l;
    passes_ = std::move(passes);
    units_.resize(nUnits);
    passDone_.resize(passes_.size(), 0);
    const uint32_t nPasses = passCount();
    const uint32_t minBefore = minPasses_;
    minPasses_ = std::min(nPasses, l.minPasses ? std::max(2u, l.minPasses) : 4u);
    if (!adaptive_) {
        for (uint32_t u = before; u < nUnits; ++u) queue(u, 0.0);
        return;
    }
    if (minPasses_ <= minBefore) return;
    for (uint32_t t = 0; t < tileCount(); ++t) {
        for (uint32_t p = tileScheduled_[t]; p < minPasses_; ++p) queue(index({t, p}), 0.0);
        tileScheduled_[t] = std::max(tileScheduled_[t], minPasses_);
    }
}

uint32_t UnitBook::take() {
    const uint32_t u = pending_.begin()->second;
    pending_.erase(pending_.begin());
    units_[u].state = UnitState::Leased;
    ++leased_;
    return u;
}

void UnitBook::queue(uint32_t u, double key) {
    units_[u].key = key;
    units_[u].state = UnitState::Pending;
    pending_.insert({key, u});
}

bool UnitBook::giveBack(uint32_t u) {
    if (units_[u].state != UnitState::Leased) return false;
    --leased_;
    queue(u, units_[u].key);
    return true;
}

void UnitBook::stopAll() {
    for (Unit& u : units_)
        if (u.state == UnitState::Leased) u.state = UnitState::Pending;
    leased_ = 0;
    pending_.clear();
}

int UnitBook::fail(uint32_t u) {
    Unit& unit = units_[u];
    if (unit.state == UnitState::Leased) --leased_;
    unit.state = UnitState::Pending;
    return ++unit.attempts;
}

std::vector<uint32_t> UnitBook::attempted() const {
    std::vector<uint32_t> out;
    for (uint32_t u = 0; u < units_.size(); ++u)
        if (units_[u].attempts > 0) out.push_back(u);
    return out;
}

bool UnitBook::beginMerge(uint32_t u) {
    Unit& unit = units_[u];
    if (unit.state == UnitState::Leased) --leased_;
    if (unit.state == UnitState::Done || unit.state == UnitState::Merging) return false;
    unit.state = UnitState::Merging;
    return true;
}

void UnitBook::abortMerge(uint32_t u, bool requeue) {
    if (units_[u].state != UnitState::Merging) return;
    if (requeue)
        queue(u, units_[u].key);
    else
        units_[u].state = UnitState::Pending;
}

void UnitBook::resumeLease(uint32_t u) {
    if (units_[u].state != UnitState::Merging) return;
    units_[u].state = UnitState::Leased;
    ++leased_;
}

bool UnitBook::finishMerge(uint32_t u) {
    const UnitId i = id(u);
    units_[u].state = UnitState::Done;
    ++done_;
    ++passDone_[i.pass];
    if (adaptive_) ++tileMerged_[i.tile];
    bool advanced = false;
    while (passesDone_ < passes_.size() && passDone_[passesDone_] == tiles_.size()) {
        ++passesDone_;
        advanced = true;
    }
    return advanced;
}

void UnitBook::recount() {
    const uint32_t n = uint32_t(units_.size()), nTiles = tileCount();
    done_ = leased_ = passesDone_ = 0;
    pending_.clear();
    std::fill(passDone_.begin(), passDone_.end(), 0);
    if (adaptive_) std::fill(tileMerged_.begin(), tileMerged_.end(), 0);
    for (uint32_t u = 0; u < n; ++u) {
        if (units_[u].state != UnitState::Done) {
            units_[u].state = UnitState::Pending;
            continue;
        }
        ++done_;
        const UnitId i = id(u);
        ++passDone_[i.pass];
        if (adaptive_) ++tileMerged_[i.tile];
    }
    while (passesDone_ < passes_.size() && passDone_[passesDone_] == nTiles) ++passesDone_;
}

void UnitBook::restoreEnded(const std::vector<uint8_t>& merged,
                            const std::vector<uint32_t>& scheduled,
                            const std::vector<double>& tileErrors,
                            const std::vector<uint8_t>& reliable) {
    for (uint32_t u = 0; u < units_.size() && u < merged.size(); ++u)
        units_[u].state = merged[u] ? UnitState::Done : UnitState::Pending;
    recount();
    if (!adaptive_) return;
    for (uint32_t t = 0; t < tileCount(); ++t) {
        if (t < scheduled.size()) tileScheduled_[t] = std::min(scheduled[t], passCount());
        if (t < tileErrors.size()) tileError_[t] = tileErrors[t];
        if (t < reliable.size()) tileReliable_[t] = reliable[t];
    }
}

void UnitBook::rebuildAfterRecovery() {
    const uint32_t n = uint32_t(units_.size()), nTiles = tileCount();
    recount();
    if (!adaptive_) {
        for (uint32_t u = 0; u < n; ++u)
            if (units_[u].state != UnitState::Done) queue(u, 0.0);
        return;
    }
    for (uint32_t t = 0; t < nTiles; ++t) {
        uint32_t upTo = minPasses_;
        for (uint32_t p = 0; p < passCount(); ++p)
            if (units_[index({t, p})].state == UnitState::Done) upTo = std::max(upTo, p + 1);
        for (uint32_t p = 0; p < upTo; ++p)
            if (units_[index({t, p})].state != UnitState::Done) queue(index({t, p}), 0.0);
        tileScheduled_[t] = upTo;
    }
}

void UnitBook::setTileError(uint32_t t, double relMse, bool reliable) {
    if (!adaptive_) return;
    tileError_[t] = std::isnan(relMse) ? INFINITY : relMse;
    tileReliable_[t] = reliable;
}

Refinement UnitBook::refine(double target) {
    Refinement plan = planRefinement({tiles_, passes_, tileMerged_, tileScheduled_, tileError_,
                                      tileReliable_, minPasses_, target});
    if (!plan.ready) return plan;
    for (const Refinement::More& m : plan.more) {
        for (uint32_t q = 0; q < m.passes; ++q)
            queue(index({m.tile, tileScheduled_[m.tile] + q}), m.key);
        tileScheduled_[m.tile] += m.passes;
    }
    return plan;
}

}  // namespace tessera::job
