// A path_guided job's training across the farm (guide_training.h).
#include "guide_training.h"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <limits>

#include "tessera/error.h"
#include "tessera/farm/common.h"
#include "tessera/render/guiding/guide_wire.h"

namespace tessera::coord {

namespace {

constexpr const char* kGuidedIntegrator = "path_guided";

GuideConfig configOf(const v1::GuideFacts& f) {
    GuideConfig c;
    c.trainingSpp = int(f.training_spp());
    c.trainingBudget = f.training_budget();
    c.params.spatialThreshold = f.spatial_threshold();
    c.params.directionalThreshold = f.directional_threshold();
    c.params.maxBytes = size_t(f.max_guide_bytes());
    c.minGain = f.min_gain();
    return c;
}

}  // namespace

std::string guideFactsOf(const SceneIntegrator& in, const std::string& overrideType,
                         const std::string& file, std::optional<v1::GuideFacts>* facts) {
    facts->reset();
    const bool overridden = !overrideType.empty();
    if ((overridden ? overrideType : in.type) != kGuidedIntegrator) return {};
    GuideConfig c;
    // An overridden integrator is built with its defaults, whatever the scene's sets.
    if (!overridden)
        for (const SceneIntegrator::Number& n : in.numbers) {
            std::string why;
            if (setGuideParameter(c, n.name, n.value, &why) && !why.empty())
                return fmt::format("{}:{}: integrator {}: property \"{}\": {}", file, n.line,
                                   kGuidedIntegrator, n.name, why);
        }
    v1::GuideFacts* out = &facts->emplace();
    out->set_training_spp(uint32_t(c.trainingSpp));
    out->set_training_budget(c.trainingBudget);
    out->set_spatial_threshold(c.params.spatialThreshold);
    out->set_directional_threshold(c.params.directionalThreshold);
    out->set_max_guide_bytes(uint64_t(c.params.maxBytes));
    out->set_min_gain(c.minGain);
    return {};
}

GuideTraining::GuideTraining(const v1::GuideFacts& facts, const job::UnitLayout& image)
    : config_(configOf(facts)), image_(image) {
    // The schedule of the job's first samples: an extension renders more of the same image,
    // with the guide its first samples were rendered with.
    const uint64_t spp = image.earlierSpp.empty() ? image.spp : image.earlierSpp.front();
    schedule_ = trainingSchedule(config_, spp);
    if (schedule_.size() >= kMaxIterations)
        throwError("path_guided: {} training iterations; at most {} can be planned",
                   schedule_.size(), kMaxIterations - 1);
    guide_ = std::make_unique<Guide>(Guide::first());
    if (!done()) beginIteration();
}

void GuideTraining::beginIteration() {
    job::UnitLayout l;
    l.width = image_.width;
    l.height = image_.height;
    l.tileSize = image_.tileSize;
    l.spp = l.passSpp = schedule_[iteration_];
    book_ = job::UnitBook(l, kMaxTiles);
    book_.scheduleInitial();
    stats_ = GuideStats::next(*guide_, config_.params);
    complete_ = learning_ = false;
}

bool GuideTraining::current(uint32_t u) const {
    return isTrainingUnit(u) && !done() && iterationOf(u) == iteration_ && tileOf(u) < book_.size();
}

bool GuideTraining::giveBack(uint32_t u) { return current(u) && book_.giveBack(tileOf(u)); }

int GuideTraining::fail(uint32_t u) {
    if (!current(u) || book_[tileOf(u)].state != job::UnitState::Leased) return 0;
    return book_.fail(tileOf(u));
}

void GuideTraining::queue(uint32_t u) {
    if (current(u)) book_.queue(tileOf(u), 0);
}

int GuideTraining::attempts(uint32_t u) const { return current(u) ? book_[tileOf(u)].attempts : 0; }

void GuideTraining::describeUnit(uint32_t u, v1::WorkUnit* out) const {
    const uint32_t tile = tileOf(u);
    out->set_unit(u);
    out->set_tile_index(tile);
    out->set_pass(0);
    farm::toProto(book_.tiles()[tile], out->mutable_tile());
    out->set_sample_begin(firstSample_);
    out->set_sample_end(firstSample_ + schedule_[iteration_]);
    v1::GuideUnit* g = out->mutable_guide();
    if (digest_.size > 0) *g->mutable_digest() = farm::toProto(digest_);
    g->set_training(true);
    g->set_iteration(iteration_);
}

void GuideTraining::describeImageUnit(v1::WorkUnit* out) const {
    v1::GuideUnit* g = out->mutable_guide();
    if (digest_.size > 0) *g->mutable_digest() = farm::toProto(digest_);
}

GuideTraining::Outcome GuideTraining::accept(uint32_t u, std::string_view bytes, std::string* why,
                                             bool* complete) {
    *complete = false;
    if (!current(u) || book_[tileOf(u)].state != job::UnitState::Leased) return Outcome::Duplicate;
    const uint32_t tile = tileOf(u);
    StatsExpectation e;
    e.iteration = iteration_;
    e.samples = uint64_t(book_.tiles()[tile].area()) * schedule_[iteration_];
    try {
        addStats(*stats_, bytes, e);
    } catch (const std::exception& ex) {
        *why = ex.what();
        return Outcome::Refused;
    }
    book_.beginMerge(tile);
    book_.finishMerge(tile);
    statsBytes_ += bytes.size();
    if (book_.done() == book_.size()) {
        complete_ = true;
        *complete = true;
    }
    return Outcome::Taken;
}

std::optional<GuideTraining::Learning> GuideTraining::beginLearning() {
    if (!complete_ || learning_ || released_ || done()) return std::nullopt;
    learning_ = true;
    return Learning{stats_, double(schedule_[iteration_]), config_, iteration_,
                    uint32_t(schedule_.size())};
}

GuideTraining::Learnt GuideTraining::learnGuide(const Learning& l) {
    Learnt out;
    const double ratio = l.stats->momentRatio();
    out.kept = keepsGuide(l.config, l.iteration, l.planned, ratio);
    out.gain = 1 - ratio;
    if (!out.kept) return out;
    out.guide = std::make_unique<Guide>(learn(*l.stats, l.spp, l.config.params));
    out.bytes = std::make_shared<const std::string>(saveGuide(*out.guide));
    out.digest = digestOf(*out.bytes);
    return out;
}

bool GuideTraining::install(const Learning& l, Learnt learnt) {
    if (released_ || done() || !learning_ || l.iteration != iteration_) return false;
    stats_.reset();
    previous_ = std::move(current_);
    previousDigest_ = digest_;
    if (learnt.kept) {
        guide_ = std::move(learnt.guide);
        current_ = std::move(learnt.bytes);
        digest_ = learnt.digest;
        guideBytes_ = current_->size();
    } else {
        // The guide did not pay: the training ends here, and the image's units carry no
        // guide, as a local render's image has none.
        guide_.reset();
        current_.reset();
        digest_ = Digest{};
        guideBytes_ = 0;
        schedule_.resize(iteration_ + 1);
        leftOut_ = true;
    }
    lastStatsBytes_ = statsBytes_;
    statsBytes_ = 0;
    firstSample_ += schedule_[iteration_];
    ++iteration_;
    complete_ = learning_ = false;
    if (!done()) beginIteration();
    return true;
}

void GuideTraining::release() {
    book_.stopAll();
    stats_.reset();
    current_.reset();
    previous_.reset();
    released_ = true;
}

std::shared_ptr<const std::string> GuideTraining::blob(const Digest& d) const {
    if (current_ && d == digest_) return current_;
    if (previous_ && d == previousDigest_) return previous_;
    return nullptr;
}

}  // namespace tessera::coord
