// path_guided's training parameters, read and checked in one place for the integrator (from
// the scene's XML) and for a farm's coordinator (which lays out the statistics, learns and
// schedules the iterations without the renderer): both must hold the same values to the bit.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "tessera/render/guiding/sd_tree.h"

namespace tessera {

struct GuideConfig {
    GuideParams params;
    int trainingSpp = 1;            // samples per pixel of the first iteration; each next doubles
    float trainingBudget = 0.125f;  // training samples at most, as a share of the image's
    // The guide is kept only while it pays: an iteration judged (keepsGuide) whose statistics
    // say the guide would cut its guided vertices' second moment by less than this share
    // (1 - GuideStats::momentRatio()) ends the training, and the image is rendered without a
    // guide. 0: the guide is always kept.
    float minGain = 0.3f;
};

// The first iteration whose statistics judge the guide in a long training: the two before it
// learn from the schedule's first two, smallest shares of records, too few to say what a
// guide of the region can do.
inline constexpr size_t kFirstJudged = 2;

// Whether the guide iteration `k` of a schedule of `planned` iterations rendered with is kept,
// from `momentRatio`, that iteration's GuideStats::momentRatio(): false ends the training,
// and the image renders without a guide. Judged from kFirstJudged on, and at the last
// iteration of a shorter schedule (from the second: the first renders with no guide learnt),
// so that a short render does not keep a guide nothing has weighed. The farm's coordinator
// and the local trainer decide alike.
bool keepsGuide(const GuideConfig& c, size_t k, size_t planned, double momentRatio);

// path_guided's parameters that shape the training, by their XML names: the coordinator and
// the integrator read exactly these (setGuideParameter).
struct GuideParameter {
    const char* name;
    bool integer;  // an <integer>, else a <float>
};
inline constexpr GuideParameter kGuideParameters[] = {
    {"trainingSpp", true},           {"trainingBudget", false}, {"spatialThreshold", false},
    {"directionalThreshold", false}, {"guideKiB", true},        {"minGain", false}};

// The spp of each training iteration for an image of imageSpp: trainingSpp, twice that, ...
// while their sum stays within trainingBudget * imageSpp.
std::vector<uint64_t> trainingSchedule(const GuideConfig& c, uint64_t imageSpp);

// Sets path_guided's parameter `name` (its XML name: trainingSpp, trainingBudget,
// spatialThreshold, directionalThreshold, guideKiB, minGain) to `value`. Returns true for those
// names (false for any other name, nothing set); *why is set non-empty when the value is refused
// (the integrator's message, e.g. "must be at least 1"), and then nothing is set. The float
// parameters are rounded to float first, as the scene's <float> gives them, and the integers
// must be integers.
bool setGuideParameter(GuideConfig& c, std::string_view name, double value, std::string* why);

}  // namespace tessera
