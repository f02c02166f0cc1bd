// Identifiers a peer must not guess: lease and worker ids are bearer names (whoever sends one
// acts on that lease or as that worker), so they carry 128 bits from the system's CSPRNG.
#pragma once

#include <openssl/rand.h>

#include <string>

#include "tessera/error.h"

namespace tessera::coord {

inline std::string randomHex(size_t bytes = 16) {
    unsigned char buf[64];
    if (bytes > sizeof buf || RAND_bytes(buf, int(bytes)) != 1)
        throwError("the system's random generator failed");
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
