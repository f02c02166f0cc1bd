#include "tessera/farm/blob_dir.h"

#include <unistd.h>

#include <atomic>
#include <fstream>
#include <sstream>

#include "tessera/error.h"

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
    std::ifstream in(pathOf(d), std::ios::binary);
    if (!in) throwError("blob {} is not stored", d.str());
    std::ostringstream ss;
    ss << in.rdbuf();
    return std::move(ss).str();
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

BlobDir::Writer::Writer(BlobDir& dir, Digest d) : dir_(dir), digest_(std::move(d)) {
    static std::atomic<uint64_t> counter{0};
    fs::path target = dir_.pathOf(digest_);
    tmp_ = target;
    tmp_ += ".tmp." + std::to_string(getpid()) + "." + std::to_string(++counter);
    f_ = std::fopen(tmp_.c_str(), "wb");
    if (!f_) throwError("cannot write {}", tmp_.string());
}

BlobDir::Writer::~Writer() {
    if (f_) std::fclose(f_);
    if (!done_) {
        std::error_code ec;
        fs::remove(tmp_, ec);
    }
}

void BlobDir::Writer::append(const std::string& chunk) {
    if (received_ + chunk.size() > digest_.size)
        throwError("blob {} is longer than its digest says", digest_.str());
    if (!chunk.empty() && std::fwrite(chunk.data(), 1, chunk.size(), f_) != chunk.size())
        throwError("cannot write {}", tmp_.string());
    hash_.update(chunk);
    received_ += chunk.size();
}

void BlobDir::Writer::commit() {
    if (received_ != digest_.size)
        throwError("blob {} ended after {} bytes", digest_.str(), received_);
    std::string got = hash_.finishHex();
    if (got != digest_.sha256)
        throwError("blob data does not match its digest {} (got sha256 {})", digest_.str(), got);
    if (std::fflush(f_) != 0 || std::fclose(f_) != 0) {
        f_ = nullptr;
        throwError("cannot write {}", tmp_.string());
    }
    f_ = nullptr;
    fs::rename(tmp_, dir_.pathOf(digest_));
    done_ = true;
}

}  // namespace tessera::farm
