// Identifiers a peer must not guess: lease and worker ids are bearer names (whoever sends one
// acts on that lease or as that worker), so they carry 128 bits from the system's CSPRNG.
#pragma once

#include <openssl/rand.h>

#include <algorithm>
#include <cstring>
#include <string>

#include "tessera/error.h"

namespace tessera::coord {

// The CSPRNG's bytes, drawn a few kilobytes at a time: OpenSSL's RAND_bytes costs
// microseconds a call (provider lookups and locks) whatever the size, and a busy coordinator
// names a lease for every unit it hands out. The coordinator never forks, so no two
// processes share a thread's pool.
inline void randomBytes(unsigned char* out, size_t n) {
    struct Pool {
        unsigned char bytes[4096];
        size_t left = 0;
    };
    thread_local Pool pool;
    while (n > 0) {
        if (pool.left == 0) {
            if (RAND_bytes(pool.bytes, int(sizeof pool.bytes)) != 1)
                throwError("the system's random generator failed");
            pool.left = sizeof pool.bytes;
        }
        const size_t take = std::min(n, pool.left);
        unsigned char* from = pool.bytes + sizeof pool.bytes - pool.left;
        std::memcpy(out, from, take);
        // Bytes handed out are not kept where a later read of the pool could find them.
        std::memset(from, 0, take);
        pool.left -= take;
        out += take;
        n -= take;
    }
}

inline std::string randomHex(size_t bytes = 16) {
    unsigned char buf[64];
    if (bytes > sizeof buf) throwError("randomHex: at most {} bytes", sizeof buf);
    randomBytes(buf, bytes);
    static const char* hex = "0123456789abcdef";
    std::string s;
    s.reserve(bytes * 2);
    for (size_t i = 0; i < bytes; ++i) {
        s += hex[buf[i] >> 4];
        s += hex[buf[i] & 15];
    }
    return s;
}

}  // namespace tessera::coord
