// A job rendered in this process. The job model (tessera/job/unit_book.h) cuts it into units
// and plans a target-error job's passes by the same rule as the farm's coordinator; render
// threads take the book's units in its order, render them and merge them into the job's
// job::JobImage, as workers and the coordinator do over gRPC.
//
// A uniform job's passes are merged whole and in order: a unit rendered ahead of its pass
// waits until the pass before is complete (threads render at most one pass ahead). Every
// onPass then sees whole passes, an interrupted render keeps the passes it finished, and the
// image does not depend on the number of threads. A target-error job's units are merged as
// they come, and each merge refines the plan, as on the farm.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>

#include "tessera/job/job_image.h"
#include "tessera/job/unit_book.h"
#include "tessera/render/render/render_core.h"
#include "tessera/render/render/training.h"

namespace tessera {

class Scene;

struct JobRenderOptions {
    // How the job is cut; its width and height are the scene camera's.
    job::UnitLayout layout;
    double targetError = 0;  // of a target-error job (layout.adaptive): the relMSE to reach
    uint64_t seed = 0;
    int threads = 0;  // 0: all cores
    RenderCore core = RenderCore::Wavefront;
    // A uniform job: after each pass is merged, with its index. A target-error job: after
    // every tile count of merges and once at the end, with the record's index. With the
    // merge lock held, on one of the render threads: the estimator does not change meanwhile.
    std::function<void(size_t, const job::JobImage&, double seconds)> onPass;
    // As units are rendered: (rendered, scheduled so far). With the merge lock held.
    std::function<void(size_t, size_t)> onProgress;
    // After each training iteration of an integrator that trains (TrainingOptions).
    std::function<void(size_t, uint64_t, double)> onTraining;
    // Set: no unit is started; the units in flight are rendered, and merged where they may
    // be (a uniform job's unfinished pass is not), then the render returns interrupted.
    const std::atomic<bool>* stop = nullptr;
};

struct JobRenderResult {
    job::UnitBook book;    // where each unit stands at the end
    job::JobImage image;   // the merged units
    job::Refinement plan;  // a target-error job's last plan
    double seconds = 0;    // training included
    bool interrupted = false;
    TrainingResult training;  // its seconds are part of `seconds`
};

JobRenderResult renderJob(const Scene& scene, const JobRenderOptions& opts);

}  // namespace tessera
