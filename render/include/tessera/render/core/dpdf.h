// Discrete probability distribution over n items, sampled by inverting its CDF.
#pragma once

#include <algorithm>
#include <vector>

namespace tessera {

class DiscretePDF {
public:
    void clear() {
        cdf_.assign(1, 0.0f);
        sum_ = 0;
    }
    void reserve(size_t n) { cdf_.reserve(n + 1); }
    void append(float w) {
        if (cdf_.empty()) cdf_.push_back(0.0f);
        cdf_.push_back(cdf_.back() + std::max(w, 0.0f));
    }
    size_t size() const { return cdf_.empty() ? 0 : cdf_.size() - 1; }
    float sum() const { return sum_; }
    // Normalises; returns the total weight before normalisation.
    float normalize() {
        sum_ = cdf_.empty() ? 0.0f : cdf_.back();
        if (sum_ > 0) {
            float inv = 1.0f / sum_;
            for (float& c : cdf_) c *= inv;
            cdf_.back() = 1.0f;
        }
        return sum_;
    }
    float pdf(size_t i) const { return cdf_[i + 1] - cdf_[i]; }
    // Picks an item for u in [0, 1); an item of zero weight is never returned.
    size_t sample(float u) const {
        auto it = std::upper_bound(cdf_.begin() + 1, cdf_.end(), u);
        size_t i = size_t(std::distance(cdf_.begin(), it)) - 1;
        return settle(std::min(i, size() - 1));
    }
    // The item sample() returns where its search lands on item i: i, or the nearest item of
    // non-zero weight when float ties at the boundaries land it on an empty bin.
    size_t settle(size_t i) const {
        while (i + 1 < size() && pdf(i) <= 0) ++i;
        while (i > 0 && pdf(i) <= 0) --i;
        return i;
    }
    // The normalised CDF: size() + 1 entries from 0 to 1.
    const std::vector<float>& cdf() const { return cdf_; }
    // As sample(), and rescales u to a fresh uniform number in [0, 1).
    size_t sampleReuse(float& u) const {
        size_t i = sample(u);
        float p = pdf(i);
        u = p > 0 ? std::clamp((u - cdf_[i]) / p, 0.0f, 0x1.fffffep-1f) : 0.0f;
        return i;
    }

private:
    std::vector<float> cdf_;
    float sum_ = 0;
};

}  // namespace tessera
