// Text that peers send and the coordinator stores, lists and writes as JSON must be valid
// UTF-8: protobuf refuses to parse a string field that is not, and nlohmann::json throws
// on it. These cut text on character boundaries and replace what is not UTF-8.
#pragma once

#include <cstddef>
#include <string>
#include <string_view>

namespace tessera::farm {

// Whether `s` is well-formed UTF-8 (no overlong forms, no surrogates, nothing above U+10FFFF).
bool isValidUtf8(std::string_view s);
// `s` with every byte that does not begin a well-formed sequence replaced by U+FFFD.
std::string toValidUtf8(std::string_view s);
// The longest prefix of the valid UTF-8 text `s` with at most `maxBytes` bytes that ends on a
// character boundary.
std::string_view utf8Prefix(std::string_view s, size_t maxBytes);
// `s` made valid and cut to at most `maxBytes` bytes on a character boundary; a cut text
// ends in "…" (which the bound includes).
std::string boundedText(std::string_view s, size_t maxBytes);

}  // namespace tessera::farm
