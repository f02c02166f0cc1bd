// The units' logs (unit_logs.h). A job's file is a sequence of entries, each a header line
// "unit attempt failed cut time worker-bytes text-bytes" and then the worker's name and the
// text, byte for byte, and a newline.
#include "unit_logs.h"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <map>

#include "tessera/farm/utf8.h"

namespace tessera::coord {

namespace fs = std::filesystem;

namespace {

constexpr size_t kMaxWorkerNameBytes = 256;

std::string encode(const UnitLogEntry& e) {
    std::string s = fmt::format("{} {} {} {} {:.3f} {} {}\n", e.unit, e.attempt, e.failed ? 1 : 0,
                                e.cut ? 1 : 0, e.timeUnix, e.worker.size(), e.text.size());
    s += e.worker;
    s += e.text;
    s += '\n';
    return s;
}

// Calls `take(entry)` for each entry of the file, in order; stops at the first torn or
// malformed one (a crash while appending). With `unit` >= 0 only that unit's text is read.
template <typename F>
void scan(const fs::path& path, int64_t unit, F take) {
    std::ifstream in(path, std::ios::binary);
    std::string header;
    while (std::getline(in, header)) {
        UnitLogEntry e;
        unsigned failed = 0, cut = 0;
        unsigned long long u = 0, attempt = 0, workerBytes = 0, textBytes = 0;
        if (std::sscanf(header.c_str(), "%llu %llu %u %u %lf %llu %llu", &u, &attempt, &failed,
                        &cut, &e.timeUnix, &workerBytes, &textBytes) != 7 ||
            workerBytes > kMaxWorkerNameBytes || textBytes > kMaxUnitLogBytes + 16 ||
            u > UINT32_MAX || attempt > UINT32_MAX)
            return;
        e.unit = uint32_t(u);
        e.attempt = uint32_t(attempt);
        e.failed = failed != 0;
        e.cut = cut != 0;
        if (unit >= 0 && int64_t(u) != unit) {
            in.seekg(std::streamoff(workerBytes + textBytes + 1), std::ios::cur);
            if (!in) return;
            continue;
        }
        e.worker.resize(workerBytes);
        e.text.resize(textBytes);
        in.read(e.worker.data(), std::streamsize(workerBytes));
        in.read(e.text.data(), std::streamsize(textBytes));
        if (!in || in.get() != '\n') return;
        // What the file holds was made valid before it was written; a damaged file is not
        // passed on as invalid text.
        e.worker = farm::toValidUtf8(e.worker);
        e.text = farm::toValidUtf8(e.text);
        take(std::move(e));
    }
}

}  // namespace

UnitLogs::UnitLogs(fs::path resultsDir, uint64_t maxJobBytes)
    : dir_(std::move(resultsDir)), maxJobBytes_(maxJobBytes) {}

std::string UnitLogs::bounded(std::string_view text, bool* cut) {
    *cut = text.size() > kMaxUnitLogBytes;
    // Only what can be kept is looked at: a hostile worker's megabytes are not repaired whole.
    return farm::boundedText(text.substr(0, kMaxUnitLogBytes + 8), kMaxUnitLogBytes);
}

void UnitLogs::record(const std::string& jobId, std::vector<UnitLogEntry> entries) {
    if (entries.empty()) return;
    std::string bytes;
    for (UnitLogEntry& e : entries) {
        bool cut = false;
        e.text = bounded(e.text, &cut);
        e.cut = e.cut || cut;
        e.worker = farm::boundedText(e.worker, kMaxWorkerNameBytes);
        bytes += encode(e);
    }
    std::lock_guard<std::mutex> g(mu_);
    const fs::path path = pathOf(dir_, jobId);
    {
        std::ofstream out(path, std::ios::binary | std::ios::app);
        out.write(bytes.data(), std::streamsize(bytes.size()));
        if (!out) {
            // The image matters more than its log: the result is merged all the same.
            spdlog::warn("job={} event=unit-log-not-written path=\"{}\"", jobId, path.string());
            return;
        }
    }
    std::error_code ec;
    if (fs::file_size(path, ec) > maxJobBytes_ && !ec) compact(jobId);
}

void UnitLogs::compact(const std::string& jobId) {
    const fs::path path = pathOf(dir_, jobId);
    std::vector<UnitLogEntry> all;
    scan(path, -1, [&](UnitLogEntry e) { all.push_back(std::move(e)); });
    // Newest first: each unit's latest attempts, within three quarters of the bound (so that
    // the file is not rewritten at every append).
    std::map<uint32_t, size_t> perUnit;
    std::vector<bool> keep(all.size(), false);
    uint64_t total = 0;
    for (size_t k = all.size(); k-- > 0;) {
        const uint64_t size = encode(all[k]).size();
        if (total + size > maxJobBytes_ / 4 * 3) break;
        if (++perUnit[all[k].unit] > kMaxUnitLogAttempts) continue;
        keep[k] = true;
        total += size;
    }
    const fs::path tmp = path.string() + ".tmp";
    {
        std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
        for (size_t k = 0; k < all.size(); ++k)
            if (keep[k]) out << encode(all[k]);
        if (!out) return;
    }
    std::error_code ec;
    fs::rename(tmp, path, ec);
    if (ec) fs::remove(tmp, ec);
}

std::vector<UnitLogEntry> UnitLogs::read(const std::string& jobId, uint32_t unit) const {
    std::vector<UnitLogEntry> out;
    {
        std::lock_guard<std::mutex> g(mu_);
        scan(pathOf(dir_, jobId), int64_t(unit),
             [&](UnitLogEntry e) { out.push_back(std::move(e)); });
    }
    if (out.size() > kMaxUnitLogAttempts)
        out.erase(out.begin(), out.end() - ptrdiff_t(kMaxUnitLogAttempts));
    return out;
}

std::vector<UnitLogEntry> UnitLogs::readAll(const std::string& jobId) const {
    std::vector<UnitLogEntry> out;
    std::lock_guard<std::mutex> g(mu_);
    scan(pathOf(dir_, jobId), -1, [&](UnitLogEntry e) { out.push_back(std::move(e)); });
    return out;
}

void UnitLogs::remove(const std::string& jobId) {
    std::lock_guard<std::mutex> g(mu_);
    std::error_code ec;
    fs::remove(pathOf(dir_, jobId), ec);
    fs::remove(pathOf(dir_, jobId).string() + ".tmp", ec);
}

}  // namespace tessera::coord
