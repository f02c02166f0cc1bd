#include "tessera/farm/blob_dir.h"

#include <unistd.h>

#include <atomic>
#include <utility>

#include "tessera/error.h"
#include "tessera/file.h"

namespace tessera::farm {

namespace fs = std::filesystem;

BlobDir::BlobDir(fs::path dir) : dir_(std::move(dir)) { fs::create_directories(dir_); }

fs::path BlobDir::pathOf(const Digest& d) const {
    if (!isValidSha256Hex(d.sha256)) throwError("'{}' is not a SHA-256 hex digest", d.sha256);
    return dir_ / d.sha256;
}

bool BlobDir::has(const Digest& d) const {
    if (!isValidSha256Hex(d.sha256)) return false;
    std::error_code ec;
    auto size = fs::file_size(dir_ / d.sha256, ec);
    return !ec && size == d.size;
}

void BlobDir::put(const Digest& d, const std::string& data) {
    Writer w(*this, d);
    w.append(data);
    w.commit();
}

std::string BlobDir::read(const Digest& d) const {
    std::optional<std::string> data = readWholeFile(pathOf(d));
    if (!data) throwError("blob {} is not stored", d.str());
    return std::move(*data);
}

uint64_t BlobDir::totalBytes() const {
    uint64_t n = 0;
    std::error_code ec;
    for (auto& e : fs::directory_iterator(dir_, ec))
        if (e.is_regular_file(ec) && isValidSha256Hex(e.path().filename().string()))
            n += e.file_size(ec);
    return n;
}

size_t BlobDir::removeTemporaries() {
    size_t n = 0;
    std::error_code ec;
    for (auto& e : fs::directory_iterator(dir_, ec)) {
        const std::string name = e.path().filename().string();
        // Writer's names: <sha256>.tmp.<pid>.<n>
        if (name.size() > 64 && isValidSha256Hex(name.substr(0, 64)) &&
            name.compare(64, 5, ".tmp.") == 0 && fs::remove(e.path(), ec))
            ++n;
    }
    return n;
}

BlobDir::Writer::Writer(BlobDir& dir, Digest d) : dir_(&dir), digest_(std::move(d)) {
    static std::atomic<uint64_t> counter{0};
    tmp_ = dir_->pathOf(digest_);
    tmp_ += ".tmp." + std::to_string(getpid()) + "." + std::to_string(++counter);
    f_.reset(std::fopen(tmp_.c_str(), "wb"));
    if (!f_) throwError("cannot write {}", tmp_.string());
}

BlobDir::Writer::Writer(Writer&& other) noexcept
    : dir_(other.dir_),
      digest_(std::move(other.digest_)),
      tmp_(std::exchange(other.tmp_, {})),
      f_(std::move(other.f_)),
      hash_(std::move(other.hash_)),
      received_(other.received_) {}

BlobDir::Writer& BlobDir::Writer::operator=(Writer&& other) noexcept {
    if (this != &other) {
        discard();
        dir_ = other.dir_;
        digest_ = std::move(other.digest_);
        tmp_ = std::exchange(other.tmp_, {});
        f_ = std::move(other.f_);
        hash_ = std::move(other.hash_);
        received_ = other.received_;
    }
    return *this;
}

BlobDir::Writer::~Writer() { discard(); }

void BlobDir::Writer::discard() noexcept {
    f_.reset();
    if (!tmp_.empty()) {
        std::error_code ec;
        fs::remove(tmp_, ec);
        tmp_.clear();
    }
}

void BlobDir::Writer::append(const std::string& chunk) {
    if (!f_) throwError("blob {} is no longer being written", digest_.str());
    if (received_ + chunk.size() > digest_.size)
        throwError("blob {} is longer than its digest says", digest_.str());
    if (!chunk.empty() && std::fwrite(chunk.data(), 1, chunk.size(), f_.get()) != chunk.size())
        throwError("cannot write {}", tmp_.string());
    hash_.update(chunk);
    received_ += chunk.size();
}

void BlobDir::Writer::commit() {
    if (!f_) throwError("blob {} is no longer being written", digest_.str());
    if (received_ != digest_.size)
        throwError("blob {} ended after {} bytes", digest_.str(), received_);
    std::string got = hash_.finishHex();
    if (got != digest_.sha256)
        throwError("blob data does not match its digest {} (got sha256 {})", digest_.str(), got);
    std::FILE* f = f_.release();
    if (std::fflush(f) != 0 || std::fclose(f) != 0) throwError("cannot write {}", tmp_.string());
    fs::rename(tmp_, dir_->pathOf(digest_));
    tmp_.clear();
}

}  // namespace tessera::farm
