// Errors that reach the user. A scene error always names file, line and column.
#pragma once

#include <fmt/format.h>

#include <stdexcept>
#include <string>
#include <string_view>

namespace tessera {

struct SourceLoc {
    std::string file;
    int line = 0;
    int column = 0;
    bool valid() const { return !file.empty(); }
    std::string str() const;
};

// `s` made fit for a one-line message: control and non-ASCII bytes as \xNN, cut after `max`
// bytes with "...". Input files may hold anything; logs and gRPC statuses must stay readable.
std::string printable(std::string_view s, size_t max = 60);

class Error : public std::runtime_error {
public:
    explicit Error(const std::string& msg) : std::runtime_error(msg) {}
};

// An error in a user-supplied input file (scene XML or mesh).
class SceneError : public Error {
public:
    SceneError(const SourceLoc& loc, const std::string& msg)
        : Error(loc.valid() ? loc.str() + ": " + msg : msg), loc_(loc), bare_(msg) {}
    const SourceLoc& where() const { return loc_; }
    const std::string& bareMessage() const { return bare_; }

private:
    SourceLoc loc_;
    std::string bare_;
};

template <typename... Args>
[[noreturn]] void throwError(fmt::format_string<Args...> f, Args&&... args) {
    throw Error(fmt::format(f, std::forward<Args>(args)...));
}

template <typename... Args>
[[noreturn]] void throwSceneError(const SourceLoc& loc, fmt::format_string<Args...> f,
                                  Args&&... args) {
    throw SceneError(loc, fmt::format(f, std::forward<Args>(args)...));
}

}  // namespace tessera
