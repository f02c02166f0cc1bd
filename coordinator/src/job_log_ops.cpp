// A farm job's convergence log on the coordinator (job_log_ops.h).
#include "job_log_ops.h"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

#include "retention.h"
#include "tessera/error.h"
#include "tessera/farm/reference.h"

namespace tessera::coord {

namespace fs = std::filesystem;
using grpc::Status;
using grpc::StatusCode;

void JobLogs::openLog(Job& j) {
    // A job that trains opens its log once training is over, so that its header can say how
    // long training took (and the rows' times include it).
    if (j.trains()) return;
    const auto& spec = j.rec.spec;
    ConvergenceMeta m;
    m.source = "farm";
    m.scene = fs::path(spec.manifest().scene().path()).filename().string();
    m.integrator = spec.integrator_name();
    // The curve is the integrator's, as for a local render, unless the job was named.
    if (spec.name() != m.scene) m.label = spec.name();
    m.image = j.rec.id + ".exr";
    m.reference = spec.reference_name();
    if (j.training && j.training->seconds >= 0) m.trainingSeconds = j.training->seconds;
    try {
        j.log.open(s_.logPath(j.rec.id), m, JobLog::stepFor(j.units.tileCount(), j.units.size()),
                   j.units.done());
        j.cpuSeconds = std::max(j.cpuSeconds, j.log.lastCpuSeconds());
    } catch (const std::exception& e) {
        s_.storage.failed("opening the convergence log of " + j.rec.id, e.what());
    }
}

Image JobLogs::loadReference(const v1::JobSpec& s) const {
    return farm::decodeReference(s_.blobs.read(farm::fromProto(s.reference())), s.width(),
                                 s.height());
}

void JobLogs::reloadReference(Job& j) {
    if (!j.rec.spec.has_reference()) return;
    try {
        j.reference = loadReference(j.rec.spec);
    } catch (const std::exception& e) {
        spdlog::warn(
            "job={} event=reference-lost error=\"{}\": its log goes on without the "
            "true error",
            j.rec.id, e.what());
    }
}

void JobLogs::logRow(Job& j) {
    if (!j.hasBuffer()) return;
    const job::JobImage& est = j.merged;
    const double pixels = double(j.rec.spec.width()) * double(j.rec.spec.height());
    ConvergenceRecord r;
    r.seconds = std::chrono::duration<double>(Clock::now() - j.startedSteady).count();
    r.cpuSeconds = j.cpuSeconds;
    r.samples = est.accumulator().totalSamples();
    r.spp = double(r.samples) / pixels;
    // Passes go out in order: the lowest count is that of the leading complete passes (of
    // the least refined tile, in a target-error job).
    const uint64_t sppMin = j.units.sppMin();
    // Until every pixel has a sample the image is partly black: no point of its curve.
    if (sppMin == 0) return;
    r.sppMin = double(sppMin);
    r.invalidSamples = est.accumulator().invalidSamples();
    // The image's estimate: between passes too (tiles then differ by a pass), once every
    // pixel has two; a target-error job's is the area-weighted mean of its tiles'.
    const double e = j.units.adaptive() ? j.errorEstimate : j.imageEstimate();
    r.estRelMSE = std::isfinite(e) && e >= 0 ? e : kNoValue;
    const v1::EstimateReliability rel =
        j.units.adaptive() ? j.estimateReliability : j.imageReliability();
    r.estReliable = hasValue(r.estRelMSE) && rel == v1::ESTIMATE_RELIABILITY_RELIABLE;
    if (j.reference.width > 0) {
        // The density-normalised image: unbiased while tiles have different sample counts.
        const ImageDiff d = compareImages(est.resolve(), j.reference);
        r.relMSE = d.relmse;
        r.mse = d.mse;
    }
    j.log.append(r, j.units.done());
}

Status JobLogs::convergence(std::unique_lock<std::mutex>& lk, const std::string& id,
                            std::vector<ConvergencePoint>* out) {
    std::vector<ConvergenceRecord> rows;
    fs::path file;
    {
        Job* j = s_.jobs.find(id);
        if (!j) return unknownJob(id);
        if (j->log.isOpen())
            rows = j->log.rows();
        else
            file = s_.logPath(id);
    }
    lk.unlock();
    const Relock relock(lk);
    // An ended job's log is read back from its file (the rows are not kept in memory).
    std::error_code ec;
    if (!file.empty() && fs::exists(file, ec)) {
        try {
            rows = readConvergenceLog(file.string()).records;
        } catch (const Error& e) {
            return Status(StatusCode::INTERNAL, e.what());
        }
    }
    out->clear();
    for (const ConvergenceRecord& r : rows) {
        if (!hasValue(r.estRelMSE) && !hasValue(r.relMSE)) continue;
        ConvergencePoint p;
        p.seconds = r.seconds;
        p.spp = r.spp;
        p.errorEstimate = hasValue(r.estRelMSE) ? r.estRelMSE : -1.0;
        p.estimateReliable = r.estReliable;
        p.relMse = hasValue(r.relMSE) ? r.relMSE : -1.0;
        out->push_back(p);
    }
    return Status::OK;
}

Status JobLogs::convergenceLog(std::unique_lock<std::mutex>& lk, const std::string& id,
                               std::string* csv) {
    if (!s_.jobs.find(id)) return unknownJob(id);
    const fs::path file = s_.logPath(id);
    lk.unlock();
    const Relock relock(lk);
    try {
        std::ifstream in(file, std::ios::binary);
        if (!in) throwError("cannot read {}", file.string());
        std::ostringstream ss;
        ss << in.rdbuf();
        *csv = std::move(ss).str();
    } catch (const Error& e) {
        return Status(StatusCode::FAILED_PRECONDITION,
                      fmt::format("job {} has no convergence log: {}", id, e.what()));
    }
    return Status::OK;
}

}  // namespace tessera::coord
