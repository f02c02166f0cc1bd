#include "journal.h"

#include <fcntl.h>
#include <fmt/format.h>
#include <libdeflate.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>
#include <thread>

#include "tessera/error.h"

namespace tessera::coord {

namespace fs = std::filesystem;

namespace {

constexpr uint32_t kRecordMagic = 0x4a535354;  // "TSSJ"

struct RecordHeader {
    uint32_t magic, unit;
    uint64_t length;
    uint32_t crc;        // of the payload
    uint32_t headerCrc;  // of the fields above
};

// libdeflate's CRC-32 is zlib's (the same values, so journals of either read alike), in a
// fraction of its time: every result's record is checked on its way to disk.
uint32_t crcOf(const void* p, size_t n) { return libdeflate_crc32(0, p, n); }

void writeAll(int fd, const char* p, size_t n, const fs::path& path) {
    while (n > 0) {
        ssize_t w = ::write(fd, p, n);
        if (w < 0) {
            if (errno == EINTR) continue;
            throwError("cannot write {}: {}", path.string(), std::strerror(errno));
        }
        p += w;
        n -= size_t(w);
    }
}

void syncDir(const fs::path& dir) {
    int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY);
    if (fd >= 0) {
        ::fsync(fd);
        ::close(fd);
    }
}

std::string journalName(uint64_t g) { return fmt::format("journal-{:08d}.bin", g); }

std::vector<std::pair<uint64_t, fs::path>> journals(const fs::path& dir) {
    std::vector<std::pair<uint64_t, fs::path>> v;
    if (!fs::exists(dir)) return v;
    for (const auto& e : fs::directory_iterator(dir)) {
        std::string n = e.path().filename().string();
        if (n.rfind("journal-", 0) != 0 || e.path().extension() != ".bin") continue;
        try {
            v.emplace_back(std::stoull(n.substr(8)), e.path());
        } catch (const std::exception&) {
        }
    }
    std::sort(v.begin(), v.end());
    return v;
}

}  // namespace

struct Journal::File {
    fs::path path;
    int fd = -1;          // -1 until its first batch is written
    uint64_t size = 0;    // bytes of whole records in it
    bool broken = false;  // a write or sync of it failed: what was queued for it is not written
    ~File() {
        if (fd >= 0) ::close(fd);
    }
};

Journal::Journal(fs::path dir, bool fsync) : dir_(std::move(dir)), fsync_(fsync) {
    fs::create_directories(dir_);
    auto existing = journals(dir_);
    generation_ = existing.empty() ? 1 : existing.back().first + 1;
    cur_ = fileOf(generation_);
    open(*cur_);  // a folder that cannot take files fails here, at the job's start
}

Journal::~Journal() {
    // Whatever is queued is written (not synced): nobody was told it is durable, and a
    // coordinator that stops without a flush leaves what a crash would.
    std::vector<Batch> batches;
    {
        std::lock_guard<std::mutex> g(mu_);
        batches.swap(queued_);
    }
    std::vector<std::shared_ptr<File>> files;
    uint64_t syncs = 0;
    flush(batches, &files, /*sync=*/false, &syncs);
}

std::shared_ptr<Journal::File> Journal::fileOf(uint64_t g) const {
    auto f = std::make_shared<File>();
    f->path = dir_ / journalName(g);
    return f;
}

void Journal::open(File& f) const {
    f.fd = ::open(f.path.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
    if (f.fd < 0) throwError("cannot open {}: {}", f.path.string(), std::strerror(errno));
    if (fsync_) syncDir(dir_);
}

uint32_t Journal::checksum(const std::string& tileExr) {
    return crcOf(tileExr.data(), tileExr.size());
}

uint32_t Journal::checksum(const char* data, size_t size) { return crcOf(data, size); }

uint64_t Journal::append(uint32_t unit, const std::string& tileExr) {
    return append(unit, tileExr, checksum(tileExr));
}

void Journal::queue(uint32_t unit, const std::string& tileExr, uint32_t crc) {
    if (queued_.empty() || queued_.back().file != cur_) queued_.push_back({cur_, {}});
    RecordHeader h{kRecordMagic, unit, tileExr.size(), crc, 0};
    h.headerCrc = crcOf(&h, offsetof(RecordHeader, headerCrc));
    std::string& b = queued_.back().bytes;
    b.append(reinterpret_cast<const char*>(&h), sizeof h);
    b.append(tileExr);
    bytes_ += sizeof h + tileExr.size();
    ++appended_;
}

uint64_t Journal::append(uint32_t unit, const std::string& tileExr, uint32_t crc) {
    std::lock_guard<std::mutex> g(mu_);
    if (broken_) {
        // The records before stay where they are; the new file is created by the next sync.
        ++generation_;
        cur_ = fileOf(generation_);
        bytes_ = 0;
        broken_ = false;
    }
    queue(unit, tileExr, crc);
    return appended_;
}

uint64_t Journal::bytesSinceRotate() const {
    std::lock_guard<std::mutex> g(mu_);
    return bytes_;
}

namespace {
std::atomic<uint64_t> gTotalSyncs{0};
}

uint64_t Journal::totalSyncs() { return gTotalSyncs.load(); }

uint64_t Journal::syncs() const {
    std::lock_guard<std::mutex> g(syncMu_);
    return syncs_;
}

std::string Journal::flush(std::vector<Batch>& batches, std::vector<std::shared_ptr<File>>* files,
                           bool sync, uint64_t* syncs) {
    for (Batch& b : batches) {
        File& f = *b.file;
        if (f.broken) continue;  // its records are in a failed range already
        if (files->empty() || files->back() != b.file) files->push_back(b.file);
        try {
            if (f.fd < 0) open(f);
            writeAll(f.fd, b.bytes.data(), b.bytes.size(), f.path);
            f.size += b.bytes.size();
        } catch (const std::exception& e) {
            // A torn batch in the middle would hide every later record from replay: cut it off
            // (if that fails too, the file takes no more records anyway).
            if (f.fd >= 0 && ::ftruncate(f.fd, off_t(f.size)) != 0) f.broken = true;
            return e.what();
        }
    }
    if (!sync) return {};
    for (const auto& f : *files) {
        ++*syncs;
        ++gTotalSyncs;
        if (syncFn_(f->fd) != 0)
            return fmt::format("cannot sync {}: {}", f->path.string(), std::strerror(errno));
    }
    return {};
}

void Journal::sync() {
    uint64_t t;
    {
        std::lock_guard<std::mutex> g(mu_);
        t = appended_;
    }
    sync(t);
}

void Journal::sync(uint64_t ticket) {
    std::unique_lock<std::mutex> l(syncMu_);
    // The mean time between callers (a call's records, however many, ask once), decayed over
    // the last dozen or so.
    const auto now = std::chrono::steady_clock::now();
    if (lastCall_.time_since_epoch().count() != 0)
        meanGap_ = 0.9 * meanGap_ + 0.1 * std::chrono::duration<double>(now - lastCall_).count();
    lastCall_ = now;
    for (;;) {
        for (const auto& [range, error] : failed_)
            if (ticket > range.first && ticket <= range.second) throwError("{}", error);
        if (synced_ >= ticket) return;
        if (!syncing_) break;
        syncCv_.wait(l);
    }
    // This caller writes and syncs for everyone queued so far.
    syncing_ = true;
    // Callers come so fast that the wait brings more of them: gathering their records into
    // this sync costs each that much latency and saves the coordinator a sync per few
    // results. Where they come slower, none waits (a wait would only delay them).
    constexpr double kGather = 0.003;
    if (fsync_ && meanGap_ < kGather) {
        l.unlock();
        std::this_thread::sleep_for(std::chrono::duration<double>(kGather));
        l.lock();
    }
    const uint64_t from = synced_;
    uint64_t upTo;
    std::vector<Batch> batches;
    {
        std::lock_guard<std::mutex> g(mu_);
        upTo = appended_;
        batches.swap(queued_);
    }
    l.unlock();
    std::vector<std::shared_ptr<File>> files;
    uint64_t syncs = 0;
    const std::string error = flush(batches, &files, fsync_, &syncs);
    l.lock();
    syncing_ = false;
    syncs_ += syncs;
    if (error.empty()) {
        synced_ = std::max(synced_, upTo);
    } else {
        // Linux may have dropped the pages of these files that the sync was to write: every
        // record in them so far fails (their units are rendered again), and new records go to
        // a fresh file, so that nothing acknowledged later depends on them.
        uint64_t all;
        {
            std::lock_guard<std::mutex> g(mu_);
            all = appended_;
            for (const auto& f : files) f->broken = true;
            broken_ = true;
        }
        failed_.push_back({{from, std::max(upTo, all)}, error});
    }
    syncCv_.notify_all();
    if (!error.empty()) throwError("{}", error);
}

std::vector<fs::path> Journal::rotate(
    const std::vector<std::pair<uint32_t, const std::string*>>& carry) {
    std::vector<fs::path> obsolete;
    for (auto& [g, p] : journals(dir_)) obsolete.push_back(p);
    std::lock_guard<std::mutex> g(mu_);
    // The current file may not exist yet (nothing written since the last rotation), or be
    // written by a sync later: it is obsolete all the same.
    if (std::find(obsolete.begin(), obsolete.end(), cur_->path) == obsolete.end())
        obsolete.push_back(cur_->path);
    ++generation_;
    cur_ = fileOf(generation_);
    bytes_ = 0;
    broken_ = false;
    for (auto& [unit, bytes] : carry) queue(unit, *bytes, checksum(*bytes));
    return obsolete;
}

void Journal::retire(const std::vector<fs::path>& obsolete) {
    sync();
    for (const auto& p : obsolete) {
        std::error_code ec;
        fs::remove(p, ec);
    }
    if (fsync_) syncDir(dir_);
}

namespace {

// One journal file, read record by record; after damage, the next offset at which an intact
// record starts (its magic, a header that checks and a payload that checks).
class RecordReader {
public:
    explicit RecordReader(const fs::path& path) : path_(path), in_(path, std::ios::binary) {
        if (!in_) throwError("cannot read {}", path.string());
        in_.seekg(0, std::ios::end);
        size_ = uint64_t(in_.tellg());
        in_.seekg(0);
    }
    uint64_t size() const { return size_; }
    // The record at `off`, if it is intact.
    bool readAt(uint64_t off, RecordHeader* h, std::string* payload) {
        if (size_ - off < sizeof *h) return false;
        in_.clear();
        in_.seekg(std::streamoff(off));
        in_.read(reinterpret_cast<char*>(h), sizeof *h);
        if (size_t(in_.gcount()) != sizeof *h || h->magic != kRecordMagic ||
            h->headerCrc != crcOf(h, offsetof(RecordHeader, headerCrc)) ||
            h->length > size_ - off - sizeof *h)
            return false;
        payload->assign(h->length, '\0');
        in_.read(payload->data(), std::streamsize(h->length));
        return uint64_t(in_.gcount()) == h->length &&
               crcOf(payload->data(), payload->size()) == h->crc;
    }
    // The first offset > `from` where an intact record starts, or size() if none.
    uint64_t nextIntact(uint64_t from) {
        const uint32_t magic = kRecordMagic;
        std::string buf(1 << 20, '\0');
        for (uint64_t base = from + 1; base + sizeof(RecordHeader) <= size_;) {
            in_.clear();
            in_.seekg(std::streamoff(base));
            in_.read(buf.data(), std::streamsize(buf.size()));
            const size_t got = size_t(in_.gcount());
            if (got < sizeof magic) break;
            for (size_t i = 0; i + sizeof magic <= got; ++i) {
                if (std::memcmp(&buf[i], &magic, sizeof magic) != 0) continue;
                RecordHeader h;
                std::string payload;
                if (readAt(base + i, &h, &payload)) return base + i;
            }
            base += got - (sizeof magic - 1);  // a magic may straddle two reads
        }
        return size_;
    }

private:
    fs::path path_;
    std::ifstream in_;
    uint64_t size_ = 0;
};

}  // namespace

Journal::ReplayStats Journal::replay(const fs::path& dir,
                                     const std::function<void(uint32_t, std::string)>& fn) {
    ReplayStats st;
    for (auto& [g, path] : journals(dir)) {
        RecordReader r(path);
        uint64_t off = 0;
        while (off < r.size()) {
            RecordHeader h;
            std::string payload;
            if (r.readAt(off, &h, &payload)) {
                off += sizeof h + h.length;
                ++st.records;
                fn(h.unit, std::move(payload));
                continue;
            }
            const uint64_t next = r.nextIntact(off);
            st.bytesSkipped += next - off;
            (next < r.size() ? st.damaged : st.tornTails) += 1;
            off = next;
        }
    }
    return st;
}

void Journal::writeCheckpoint(const fs::path& dir, const std::string& bytes, bool fsync) {
    fs::create_directories(dir);
    fs::path tmp = dir / "checkpoint.bin.tmp", fin = dir / "checkpoint.bin";
    int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (fd < 0) throwError("cannot write {}: {}", tmp.string(), std::strerror(errno));
    try {
        writeAll(fd, bytes.data(), bytes.size(), tmp);
        if (fsync && ::fsync(fd) != 0)
            throwError("cannot sync {}: {}", tmp.string(), std::strerror(errno));
    } catch (...) {
        ::close(fd);
        throw;
    }
    ::close(fd);
    fs::rename(tmp, fin);
    if (fsync) syncDir(dir);
}

std::string Journal::readCheckpoint(const fs::path& dir) {
    fs::path p = dir / "checkpoint.bin";
    if (!fs::exists(p)) return {};
    std::ifstream in(p, std::ios::binary);
    if (!in) throwError("cannot read {}", p.string());
    std::ostringstream ss;
    ss << in.rdbuf();
    return std::move(ss).str();
}

}  // namespace tessera::coord
