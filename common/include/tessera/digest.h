// Content addresses for the farm's blobs: SHA-256 (lower-case hex) plus the size in bytes.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

namespace tessera {

struct Digest {
    std::string sha256;  // 64 lower-case hex digits
    uint64_t size = 0;
    bool operator==(const Digest& o) const { return sha256 == o.sha256 && size == o.size; }
    bool operator<(const Digest& o) const {
        return sha256 != o.sha256 ? sha256 < o.sha256 : size < o.size;
    }
    // "sha256/size", for logs and messages.
    std::string str() const { return sha256 + "/" + std::to_string(size); }
};

Digest digestOf(std::string_view data);
// Streams the file; throws tessera::Error when it cannot be read.
Digest digestOfFile(const std::string& path);
// 64 lower-case hex digits: what a blob file may be called.
bool isValidSha256Hex(std::string_view s);

// Incremental hashing, for data that arrives in chunks.
class Sha256 {
public:
    Sha256();
    ~Sha256();
    Sha256(const Sha256&) = delete;
    Sha256& operator=(const Sha256&) = delete;
    // A moved-from Sha256 may only be destroyed or assigned to.
    Sha256(Sha256&& other) noexcept;
    Sha256& operator=(Sha256&& other) noexcept;
    void update(std::string_view data);
    std::string finishHex();

private:
    void* ctx_;
};

}  // namespace tessera
