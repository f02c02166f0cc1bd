#include "job_history.h"

#include <google/protobuf/io/coded_stream.h>
#include <google/protobuf/io/zero_copy_stream_impl_lite.h>
#include <libdeflate.h>

#include <cstring>

#include "tessera/farm/utf8.h"

namespace tessera::coord {

namespace {

namespace pio = google::protobuf::io;

constexpr char kMagic[4] = {'T', 'S', 'J', 'H'};
constexpr uint32_t kVersion = 1;
constexpr size_t kHeader = 12;

uint32_t crcOf(const char* p, size_t n) { return libdeflate_crc32(0, p, n); }

template <typename T, typename U>
T bitsAs(U v) {
    static_assert(sizeof(T) == sizeof(U));
    T t;
    std::memcpy(&t, &v, sizeof t);
    return t;
}

struct Decoded {
    std::vector<uint8_t> merged;
    std::vector<int> attempts;
    std::vector<uint32_t> by;
    std::vector<float> seconds;
    std::vector<uint32_t> scheduled;
    std::vector<double> tileErrors;
    std::vector<uint8_t> reliable;
    std::vector<std::string> workers;
};

std::string decode(const std::string& bytes, const UnitBook& book, Decoded* d) {
    if (bytes.size() < kHeader || std::memcmp(bytes.data(), kMagic, 4) != 0)
        return "not a job history";
    uint32_t version = 0, crc = 0;
    std::memcpy(&version, bytes.data() + 4, 4);
    std::memcpy(&crc, bytes.data() + 8, 4);
    if (version != kVersion) return "a job history of an unknown version";
    if (crc != crcOf(bytes.data() + kHeader, bytes.size() - kHeader))
        return "its checksum does not match";
    pio::CodedInputStream in(reinterpret_cast<const uint8_t*>(bytes.data() + kHeader),
                             int(bytes.size() - kHeader));
    uint32_t n = 0;
    if (!in.ReadVarint32(&n) || n != book.size()) return "it is of another unit count";
    d->merged.resize(n);
    d->attempts.resize(n);
    d->by.resize(n);
    d->seconds.resize(n);
    for (uint32_t u = 0; u < n; ++u) {
        uint32_t merged = 0, attempts = 0, secs = 0;
        if (!in.ReadVarint32(&merged) || !in.ReadVarint32(&attempts) ||
            !in.ReadVarint32(&d->by[u]) || !in.ReadLittleEndian32(&secs))
            return "it is cut short";
        d->merged[u] = merged != 0;
        d->attempts[u] = int(std::min<uint32_t>(attempts, 1u << 20));
        d->seconds[u] = bitsAs<float>(secs);
    }
    uint32_t tiles = 0;
    if (!in.ReadVarint32(&tiles)) return "it is cut short";
    if (tiles != 0 && (!book.adaptive() || tiles != book.tileCount()))
        return "its tile plan is of another layout";
    d->scheduled.resize(tiles);
    d->tileErrors.resize(tiles);
    d->reliable.resize(tiles);
    for (uint32_t t = 0; t < tiles; ++t) {
        uint64_t err = 0;
        uint32_t reliable = 0;
        if (!in.ReadVarint32(&d->scheduled[t]) || !in.ReadLittleEndian64(&err) ||
            !in.ReadVarint32(&reliable))
            return "it is cut short";
        d->tileErrors[t] = bitsAs<double>(err);
        d->reliable[t] = reliable != 0;
    }
    uint32_t workers = 0;
    if (!in.ReadVarint32(&workers) || workers > 65535) return "it is cut short";
    d->workers.resize(workers);
    for (std::string& w : d->workers) {
        uint32_t len = 0;
        if (!in.ReadVarint32(&len) || len > 4096 || !in.ReadString(&w, int(len)))
            return "it is cut short";
        w = farm::toValidUtf8(w);
    }
    for (uint32_t u = 0; u < n; ++u)
        if (d->by[u] > workers) return "a unit names a renderer it does not list";
    return {};
}

}  // namespace

std::string encodeJobHistory(const Job& j) {
    const UnitBook& b = j.units;
    std::string payload;
    {
        pio::StringOutputStream s(&payload);
        pio::CodedOutputStream out(&s);
        out.WriteVarint32(uint32_t(b.size()));
        for (uint32_t u = 0; u < b.size(); ++u) {
            const Unit& unit = b[u];
            out.WriteVarint32(unit.state == UnitState::Done ? 1 : 0);
            out.WriteVarint32(uint32_t(std::max(0, unit.attempts)));
            out.WriteVarint32(unit.by);
            out.WriteLittleEndian32(bitsAs<uint32_t>(unit.seconds));
        }
        const uint32_t tiles = b.adaptive() ? b.tileCount() : 0;
        out.WriteVarint32(tiles);
        for (uint32_t t = 0; t < tiles; ++t) {
            out.WriteVarint32(b.tileScheduled(t));
            out.WriteLittleEndian64(bitsAs<uint64_t>(b.tileError(t)));
            out.WriteVarint32(b.tileReliable(t) ? 1 : 0);
        }
        out.WriteVarint32(uint32_t(j.unitWorkers.size()));
        for (const std::string& w : j.unitWorkers) {
            out.WriteVarint32(uint32_t(w.size()));
            out.WriteString(w);
        }
    }
    std::string bytes(kHeader, '\0');
    std::memcpy(bytes.data(), kMagic, 4);
    std::memcpy(bytes.data() + 4, &kVersion, 4);
    const uint32_t crc = crcOf(payload.data(), payload.size());
    std::memcpy(bytes.data() + 8, &crc, 4);
    return bytes + payload;
}

std::string applyJobHistory(const std::string& bytes, bool ended, Job* j) {
    Decoded d;
    if (std::string bad = decode(bytes, j->units, &d); !bad.empty()) return bad;
    if (ended) j->units.restoreEnded(d.merged, d.scheduled, d.tileErrors, d.reliable);
    j->unitWorkers = d.workers;
    j->unitWorkerIndex.clear();
    for (uint32_t u = 0; u < j->units.size(); ++u) {
        if (ended) j->units.setAttempts(u, d.attempts[u]);
        // A running job's merged set is its checkpoint's and journals': who rendered a unit
        // is kept only for units merged both there and here.
        if (ended || (d.merged[u] && j->units[u].state == UnitState::Done))
            j->units.renderedBy(u, uint16_t(d.by[u]), d.seconds[u]);
    }
    return {};
}

std::string encodeUnitFailures(const std::vector<v1::UnitAttempt>& attempts) {
    v1::UnitInfo info;
    for (const v1::UnitAttempt& a : attempts) *info.add_failures() = a;
    return info.SerializeAsString();
}

bool decodeUnitFailures(const std::string& bytes, std::vector<v1::UnitAttempt>* out) {
    v1::UnitInfo info;
    if (!info.ParseFromString(bytes)) return false;
    out->assign(info.failures().begin(), info.failures().end());
    return true;
}

}  // namespace tessera::coord
