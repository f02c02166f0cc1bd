#include "job_log.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <fstream>
#include <sstream>

#include "tessera/error.h"

namespace tessera::coord {

namespace fs = std::filesystem;

uint32_t JobLog::stepFor(uint32_t tiles, uint64_t units) {
    const uint64_t quarterPass = (uint64_t(tiles) + 3) / 4;
    const uint64_t cap = (units + 255) / 256;
    return uint32_t(std::max<uint64_t>({1, quarterPass, cap}));
}

namespace {
// The rows of an existing log. A crash can tear only the last line (rows are flushed one at
// a time), so an unterminated last line is left out; anything else unreadable starts anew.
std::vector<ConvergenceRecord> readRows(const fs::path& path, const fs::path& scratch) {
    std::error_code ec;
    if (!fs::exists(path, ec)) return {};
    std::string text;
    {
        std::ifstream in(path, std::ios::binary);
        std::ostringstream s;
        s << in.rdbuf();
        text = s.str();
    }
    if (!text.empty() && text.back() != '\n') text.resize(text.rfind('\n') + 1);  // npos+1 = 0
    try {
        {
            std::ofstream o(scratch, std::ios::binary | std::ios::trunc);
            o << text;
            if (!o) throwError("cannot write {}", scratch.string());
        }
        return readConvergenceLog(scratch.string()).records;
    } catch (const Error& e) {
        spdlog::warn("event=convergence-log-unreadable file={} error=\"{}\": started anew",
                     path.string(), e.what());
        return {};
    }
}
}  // namespace

void JobLog::open(const fs::path& path, const ConvergenceMeta& meta, uint32_t step, uint32_t done) {
    close();
    path_ = path;
    step_ = std::max(1u, step);
    const fs::path tmp = path.string() + ".tmp";
    rows_ = readRows(path, tmp);
    // The rows kept go into a new file that replaces the old one only once written, so that
    // a crash meanwhile loses nothing; the writer then appends to it under its final name.
    writer_.open(tmp.string(), meta);
    for (const ConvergenceRecord& r : rows_) writer_.append(r);
    fs::rename(tmp, path);
    lastDone_ = done;
}

bool JobLog::due(uint32_t done, bool passCompleted, bool last) const {
    if (!isOpen()) return false;
    const uint32_t since = done - std::min(done, lastDone_);
    return last || since >= step_ || (passCompleted && since >= std::max(1u, step_ / 4));
}

void JobLog::append(ConvergenceRecord r, uint32_t done) {
    r.pass = rows_.size();
    rows_.push_back(r);
    lastDone_ = done;
    try {
        writer_.append(r);
    } catch (const Error& e) {
        spdlog::warn("event=convergence-log-write-failed file={} error=\"{}\"", path_.string(),
                     e.what());
    }
}

void JobLog::close() {
    writer_ = ConvergenceLogWriter();
    rows_.clear();
}

}  // namespace tessera::coord
