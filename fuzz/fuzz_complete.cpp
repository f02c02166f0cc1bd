// A worker's CompleteWork as the coordinator receives it, values and structure: every input
// is the result of a freshly leased unit of a running job (or, with bit 1 of the first byte,
// of two, in one call), handed to Coordinator::complete in-process. The first byte's lowest
// bit chooses how the rest is read:
//   even: the tile EXR's bytes as they are (structure: headers, channels, compression);
//   odd:  a tile built from the bytes (region near the unit's, sample range, invalid count,
//         and every R, G, B, W, N from the input, with NaN, infinities, huge and negative
//         values likely) and encoded as a worker would, so that values reach the checks.
// Bit 2 of the first byte: the first result is a failure whose message is the input's bytes
// as they are (any bytes, as a peer that skips protobuf's UTF-8 check would send).
// After each call the coordinator must still be consistent: the unit merged or back in the
// queue (never stuck leased), the merged image finite and non-negative (the job's filter
// has no negative weights), and what it lists of the job and its units valid UTF-8 that the
// protocol and the JSON writer take. Anything else aborts: a finding.
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <limits>
#include <memory>
#include <string>

#include "coordinator.h"
#include "store.h"
#include "tessera/digest.h"
#include "tessera/farm/common.h"
#include "tessera/farm/json.h"
#include "tessera/image.h"
#include "tessera/weighted_tile.h"

using namespace tessera;

namespace {

// Reads values off the input, front to back; zeros once it is used up (so that any input,
// however short, builds a whole tile). The harness is also built by gcc for replays, which
// has no libFuzzer's FuzzedDataProvider.
class Bytes {
public:
    Bytes(const uint8_t* p, size_t n) : p_(p), n_(n) {}
    template <class T>
    T take() {
        T v{};
        unsigned char buf[sizeof(T)] = {};
        for (size_t i = 0; i < sizeof(T) && n_ > 0; ++i, ++p_, --n_) buf[i] = *p_;
        std::memcpy(&v, buf, sizeof(T));
        return v;
    }
    // In [lo, hi].
    int range(int lo, int hi) { return lo + int(take<uint16_t>() % uint32_t(hi - lo + 1)); }

private:
    const uint8_t* p_;
    size_t n_;
};

struct Farm {
    std::unique_ptr<coord::Coordinator> c;
    std::string worker, job;
    uint64_t inputs = 0;
};

std::filesystem::path stateDir() {
    const char* t = std::getenv("TMPDIR");
    return std::filesystem::path(t ? t : "/tmp") /
           ("tessera-fuzz-complete-" + std::to_string(::getpid()));
}

// The job's scene file, from which the coordinator takes its filter: a box of radius 2.5, a
// 2-pixel border and weights in [0, 1].
const std::string kScene =
    "<scene><camera type=\"perspective\"><rfilter type=\"box\"><float name=\"radius\" "
    "value=\"2.5\"/></rfilter></camera></scene>";

// A 48x40 image in 16-pixel tiles (the last row and column smaller), the scene's filter with
// a 2-pixel border, passes of 2 samples: enough passes never to run out.
void newJob(Farm& f) {
    v1::JobSpec s;
    s.mutable_manifest()->mutable_scene()->set_path("scene.xml");
    *s.mutable_manifest()->mutable_scene()->mutable_digest() = farm::toProto(digestOf(kScene));
    s.set_width(48);
    s.set_height(40);
    s.set_spp(1 << 16);
    s.set_pass_spp(2);
    s.set_tile_size(16);
    s.set_integrator_name("fuzz");
    grpc::Status st = f.c->submit(s, &f.job);
    if (!st.ok()) std::abort();
}

void start(Farm& f) {
    f.c.reset();
    std::filesystem::remove_all(stateDir());
    coord::CoordinatorOptions o;
    o.stateDir = stateDir();
    o.fsync = false;
    o.unitSeconds = 0;
    // Every bad tile is a failed attempt of the unit and the worker: never fail the job or
    // blocklist the worker for it here.
    o.maxAttempts = std::numeric_limits<int>::max();
    o.blocklistAfter = std::numeric_limits<int>::max();
    // Merged tiles are journaled: fold the journal often so that it stays small.
    o.checkpointEvery = std::chrono::seconds(1);
    o.checkpointJournalBytes = 1 << 20;
    f.c = std::make_unique<coord::Coordinator>(o, std::make_unique<coord::MemoryStateStore>());
    f.c->blobs().put(digestOf(kScene), kScene);
    v1::RegisterWorkerRequest r;
    r.set_name("fuzz");
    v1::RegisterWorkerReply rep;
    if (!f.c->registerWorker(r, &rep).ok()) std::abort();
    f.worker = rep.worker_id();
    newJob(f);
}

// Zero bytes mean the honest value: the seed of zeros is an honest worker.
float pick(Bytes& p, float honest) {
    switch (p.range(0, 15)) {
        case 9: return std::numeric_limits<float>::quiet_NaN();
        case 10: return std::numeric_limits<float>::infinity();
        case 11: return -std::numeric_limits<float>::infinity();
        case 12: return -p.take<float>();
        case 13: return p.take<float>();
        case 14: return std::numeric_limits<float>::max();
        case 15: return -0.0f;
        default: return honest;
    }
}

std::string builtTile(Bytes& p, const v1::WorkUnit& u) {
    WeightedTile t;
    Rect tile = farm::fromProto(u.tile());
    // Mostly the unit's own rectangle and border; sometimes another.
    if (p.range(0, 7) == 7)
        tile = Rect{p.range(-2, 40), p.range(-2, 40), p.range(0, 60), p.range(0, 60)};
    if (tile.empty()) tile = Rect{0, 0, 1, 1};
    int border = p.range(0, 7) == 7 ? p.range(0, 4) : 2;
    t.allocate(tile, border, u.width(), u.height());
    if (t.region.empty()) return {};
    t.sampleBegin = u.sample_begin();
    t.sampleEnd = u.sample_end();
    if (p.range(0, 15) == 15) t.sampleEnd += p.take<uint8_t>();
    const float n = float(u.sample_end() - u.sample_begin());
    t.invalidSamples = p.range(0, 15) == 15 ? p.take<uint64_t>() : 0;
    for (int y = t.region.y0; y < t.region.y1; ++y)
        for (int x = t.region.x0; x < t.region.x1; ++x) {
            const size_t i = t.index(x, y);
            const bool own = t.tile.contains(x, y);
            const float v = 0.5f * n;
            for (int c = 0; c < 3; ++c) t.rgbw[i * 4 + c] = pick(p, own ? v : 0.1f * v);
            t.rgbw[i * 4 + 3] = pick(p, own ? n : 0.1f * n);
            t.count[i] = p.range(0, 31) == 31 ? p.take<uint32_t>() : (own ? uint32_t(n) : 0u);
        }
    return encodeTileExr(t);
}

// What clients read of the job and its failed units: every string must survive the protocol
// (proto3 refuses to parse a string that is not UTF-8) and the strict JSON writer.
void checkListings(Farm& f, const v1::JobInfo& info) {
    auto roundTrips = [](const google::protobuf::Message& m) {
        std::unique_ptr<google::protobuf::Message> back(m.New());
        return back->ParseFromString(m.SerializeAsString());
    };
    v1::ListUnitsRequest req;
    req.set_job_id(f.job);
    req.set_failed_only(true);
    // The last failed units (the latest failures): the job never fails here, so the whole
    // list only grows.
    req.set_limit(1);
    v1::ListUnitsReply units;
    if (!f.c->units(req, &units).ok()) std::abort();
    req.set_limit(16);
    req.set_offset(units.total() > 16 ? units.total() - 16 : 0);
    units.Clear();
    if (!f.c->units(req, &units).ok()) std::abort();
    try {
        (void)farm::jobJson(info).dump();
        for (const v1::UnitInfo& u : units.units()) (void)farm::unitJson(u).dump();
    } catch (const std::exception& e) {
        std::fprintf(stderr, "a listing cannot be written as JSON: %s\n", e.what());
        std::abort();
    }
    if (!roundTrips(info) || !roundTrips(units)) {
        std::fprintf(stderr, "a listing is not valid for the protocol (UTF-8?)\n");
        std::abort();
    }
}

void checkInvariants(Farm& f, bool failed) {
    v1::JobInfo info;
    if (!f.c->getJob(f.job, &info).ok()) std::abort();
    if (failed) checkListings(f, info);
    // Every unit leased here is completed in the same call: after it nothing may stay leased.
    if (info.units_leased() != 0 || info.state() != v1::JOB_STATE_RUNNING) {
        std::fprintf(stderr, "job %s: state %d, %u units leased after the completion\n",
                     f.job.c_str(), int(info.state()), info.units_leased());
        std::abort();
    }
    // Every so often, the merged image itself (resolving it costs more than one input).
    if (f.inputs % 64 != 0) return;
    std::string png;
    uint64_t spp = 0;
    if (!f.c->preview(f.job, 0, &png, &spp).ok()) std::abort();
    std::string exr;
    bool final = false;
    if (!f.c->result(f.job, true, v1::RESULT_FORMAT_EXR, &exr, &spp, &final).ok()) std::abort();
    const std::filesystem::path p = stateDir() / "check.exr";
    {
        std::FILE* out = std::fopen(p.c_str(), "wb");
        if (!out) std::abort();
        std::fwrite(exr.data(), 1, exr.size(), out);
        std::fclose(out);
    }
    Image img = readExr(p.string());
    for (float v : img.rgb)
        if (!std::isfinite(v) || v < 0) {
            std::fprintf(stderr, "merged image holds %g\n", double(v));
            std::abort();
        }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    static Farm f = [] {
        spdlog::set_level(spdlog::level::off);
        Farm x;
        start(x);
        return x;
    }();
    if (size < 1) return 0;
    // The lease table remembers every lease of the run: start afresh now and then.
    if (++f.inputs % 100000 == 0) start(f);
    // Bit 1 of the first byte: two units leased, their results in one call (the second in
    // more_results), each built from its half of the rest.
    const bool two = (data[0] & 2) != 0;
    v1::LeaseWorkReply lease;
    if (!f.c->lease(f.worker, std::chrono::milliseconds(0), &lease, two ? 2 : 1).ok() ||
        !lease.has_work()) {
        newJob(f);  // the last one ran out of units
        return 0;
    }
    const size_t half = two && lease.more_size() > 0 ? (size_t(size) - 1) / 2 : size_t(size) - 1;
    Bytes p(data + 1, half);
    v1::CompleteWorkRequest req;
    req.set_worker_id(f.worker);
    req.set_lease_id(lease.lease_id());
    req.set_render_seconds(0.01);
    const bool failure = (data[0] & 4) != 0;
    if (failure)
        req.set_error(std::string(reinterpret_cast<const char*>(data + 1), half));
    else if (data[0] % 2 == 0)
        req.set_tile_exr(std::string(reinterpret_cast<const char*>(data + 1), half));
    else
        req.set_tile_exr(builtTile(p, lease.unit()));
    if (lease.more_size() > 0) {
        const uint8_t* rest = data + 1 + half;
        const size_t n = size - 1 - half;
        Bytes q(rest, n);
        v1::UnitResult* r = req.add_more_results();
        r->set_lease_id(lease.more(0).lease_id());
        r->set_render_seconds(0.01);
        if (data[0] % 2 == 0)
            r->set_tile_exr(std::string(reinterpret_cast<const char*>(rest), n));
        else
            r->set_tile_exr(builtTile(q, lease.more(0).unit()));
    }
    v1::CompleteWorkReply rep;
    grpc::Status st = f.c->complete(req, &rep);
    if (!st.ok()) {
        std::fprintf(stderr, "complete: %s\n", st.error_message().c_str());
        std::abort();
    }
    checkInvariants(f, failure);
    return 0;
}
