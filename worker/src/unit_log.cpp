#include "unit_log.h"

#include <spdlog/details/null_mutex.h>
#include <spdlog/spdlog.h>

#include <mutex>

#include "tessera/farm/utf8.h"

namespace tessera::workersvc {

namespace {

thread_local UnitLog* tCurrent = nullptr;

// Room kept for the line that says how many lines were left out.
constexpr size_t kTailBytes = 64;

}  // namespace

UnitLog::UnitLog(size_t maxBytes)
    : start_(std::chrono::steady_clock::now()), max_(std::max(maxBytes, kTailBytes * 2)) {}

void UnitLog::add(spdlog::level::level_enum level, std::string_view line) {
    const double t =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    const char* tag = level >= spdlog::level::err    ? "error "
                      : level >= spdlog::level::warn ? "warn  "
                                                     : "";
    std::string l = fmt::format("{:8.3f} {}{}\n", t, tag, farm::toValidUtf8(line));
    const size_t room = max_ - kTailBytes;
    if (text_.size() + l.size() > room) {
        // A line too long for the log on its own is cut rather than lost, if it is the first.
        if (!text_.empty()) {
            ++dropped_;
            return;
        }
        l = farm::boundedText(l, room - 1) + "\n";
    }
    text_ += l;
}

std::string UnitLog::text() const {
    if (dropped_ == 0) return text_;
    return text_ + fmt::format("         ({} more lines left out: the log holds {} bytes)\n",
                               dropped_, max_);
}

UnitLog* UnitLog::current() { return tCurrent; }

UnitLogScope::UnitLogScope(UnitLog& log) : previous_(tCurrent) { tCurrent = &log; }
UnitLogScope::~UnitLogScope() { tCurrent = previous_; }

void UnitLogSink::sink_it_(const spdlog::details::log_msg& msg) {
    UnitLog* log = tCurrent;
    if (!log || msg.level < spdlog::level::warn) return;
    log->add(msg.level, std::string_view(msg.payload.data(), msg.payload.size()));
}

void installUnitLogSink() {
    static std::once_flag once;
    std::call_once(once, [] {
        auto sink = std::make_shared<UnitLogSink>();
        sink->set_level(spdlog::level::warn);
        spdlog::default_logger()->sinks().push_back(std::move(sink));
    });
}

}  // namespace tessera::workersvc
