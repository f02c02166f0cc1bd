// A job's image as its units merge: the merge buffer (merge_buffer.h) and, beside it, the
// error estimate of what it holds (tessera/error_estimator.h). The coordinator keeps one per
// job and a local render one per render; both add every (tile, pass) result once, in any
// order.
#pragma once

#include <optional>
#include <string>
#include <utility>

#include "tessera/error_estimator.h"
#include "tessera/job/merge_buffer.h"

namespace tessera::job {

class JobImage {
public:
    using Reliability = ErrorEstimator::Reliability;

    JobImage() = default;
    JobImage(int width, int height) { reset(width, height); }
    void reset(int width, int height) {
        merged_.reset(width, height);
        estimate_.reset(width, height);
    }
    // Checked first: a refused tile leaves both as they were.
    void add(const WeightedTile& t) {
        merged_.check(t);
        ErrorEstimator::check(t);
        merged_.add(t);
        estimate_.add(t);
    }

    const MergeBuffer& merged() const { return merged_; }
    const ErrorEstimator& estimate() const { return estimate_; }

    // ---- The merged image (merge_buffer.h) ----
    int width() const { return merged_.width(); }
    int height() const { return merged_.height(); }
    Image resolve() const { return merged_.resolve(); }
    const Accumulator& accumulator() const { return merged_.accumulator(); }
    std::optional<Rect> regionOf(const Rect& tile) const { return merged_.regionOf(tile); }

    // ---- Its estimated error (error_estimator.h) ----
    Rect image() const { return Rect{0, 0, width(), height()}; }
    double tileRelMSE(const Rect& r) const { return estimate_.tileRelMSE(merged_, r); }
    double estimatedRelMSE() const { return tileRelMSE(image()); }
    double pixelRelMSE(int x, int y) const { return estimate_.pixelRelMSE(merged_, x, y); }
    double variance(int x, int y, int c) const { return estimate_.variance(merged_, x, y, c); }
    double ownRelMSE(const Rect& r) const { return estimate_.ownRelMSE(merged_, r); }
    std::pair<double, double> halfRelMSE(const Rect& r) const {
        return estimate_.halfRelMSE(merged_, r);
    }
    bool crossFitted(const Rect& r) const { return estimate_.crossFitted(r); }
    // All of the rectangle's estimate at once (one pass over its pixels).
    ErrorEstimator::RegionEstimate regionEstimate(const Rect& r) const {
        return estimate_.regionEstimate(merged_, r);
    }
    Reliability reliability(const Rect& r) const { return estimate_.reliability(merged_, r); }
    Reliability reliability() const { return reliability(image()); }
    bool reliable(const Rect& r) const { return reliability(r) == Reliability::Reliable; }
    bool reliable() const { return reliable(image()); }
    uint32_t passes(int x, int y) const { return estimate_.passes(x, y); }
    uint32_t minPasses(const Rect& r) const { return estimate_.minPasses(r); }
    uint32_t groups(int x, int y) const { return estimate_.groups(x, y); }

    // Everything add() has gathered, as bytes (for the coordinator's checkpoints), and back.
    // load() throws tessera::Error on bytes that are not a whole state of this version.
    std::string save() const;
    void load(const std::string& bytes);

private:
    MergeBuffer merged_;
    ErrorEstimator estimate_;
};

}  // namespace tessera::job
