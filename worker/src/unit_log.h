// A unit's log: what the worker says while preparing the scene for a unit and rendering it
// (timings, invalid samples, warnings and errors), sent with the unit's result so that
// `tessera units JOB --log UNIT` shows it. Bounded: the lines past the bound are counted,
// not kept.
#pragma once

#include <fmt/format.h>
#include <spdlog/common.h>
#include <spdlog/sinks/base_sink.h>

#include <chrono>
#include <cstddef>
#include <memory>
#include <string>
#include <string_view>

namespace tessera::workersvc {

// What a unit's log may hold, in bytes of UTF-8 (the coordinator keeps as much per attempt).
inline constexpr size_t kMaxUnitLogBytes = 16 * 1024;

class UnitLog {
public:
    explicit UnitLog(size_t maxBytes = kMaxUnitLogBytes);

    // Appends one line, prefixed by the seconds since the log began and by the level when
    // it is warn or above ("   0.012 warn  ...").
    void add(spdlog::level::level_enum level, std::string_view line);
    template <typename... Args>
    void info(fmt::format_string<Args...> f, Args&&... args) {
        add(spdlog::level::info, fmt::format(f, std::forward<Args>(args)...));
    }
    template <typename... Args>
    void warn(fmt::format_string<Args...> f, Args&&... args) {
        add(spdlog::level::warn, fmt::format(f, std::forward<Args>(args)...));
    }
    template <typename... Args>
    void error(fmt::format_string<Args...> f, Args&&... args) {
        add(spdlog::level::err, fmt::format(f, std::forward<Args>(args)...));
    }

    // The log as sent: valid UTF-8, at most maxBytes, with a last line that says how many
    // lines did not fit.
    std::string text() const;
    size_t droppedLines() const { return dropped_; }

    // The log bound to the calling thread (null: none), to which UnitLogSink forwards.
    static UnitLog* current();

private:
    friend class UnitLogScope;
    std::chrono::steady_clock::time_point start_;
    size_t max_;
    std::string text_;
    size_t dropped_ = 0;
};

// Binds `log` to the calling thread while alive: spdlog lines at warn or above that this
// thread logs (the render path's, and any library's that logs through spdlog) also go into
// it. Nests: the previous binding comes back at the end.
class UnitLogScope {
public:
    explicit UnitLogScope(UnitLog& log);
    ~UnitLogScope();
    UnitLogScope(const UnitLogScope&) = delete;
    UnitLogScope& operator=(const UnitLogScope&) = delete;

private:
    UnitLog* previous_;
};

// Forwards a message at warn or above to the calling thread's UnitLog, if any. Holds no lock
// of its own: it only touches the thread's own log.
class UnitLogSink final : public spdlog::sinks::base_sink<spdlog::details::null_mutex> {
protected:
    void sink_it_(const spdlog::details::log_msg& msg) override;
    void flush_() override {}
};

// Adds a UnitLogSink to the default logger, once (before any render thread starts).
void installUnitLogSink();

}  // namespace tessera::workersvc
