// Prometheus for tessera-worker and tessera-coordinator: the text format 0.0.4 writer, a
// scrape endpoint serving GET /metrics on its own thread (`--metrics-listen`), and the
// HOST:PORT parsing that endpoint and the coordinator's HTTP server share.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <thread>
#include <utility>

namespace httplib {
class Server;
}

namespace tessera::farm {

// Builds an exposition: one family() (HELP, TYPE) before its samples.
class PrometheusText {
public:
    void family(std::string_view name, std::string_view type, std::string_view help);
    // `labels` is `k="v",...` (values through label()), or empty.
    void sample(std::string_view name, std::string_view labels, std::string_view value);
    // A family of one unlabelled sample.
    void counter(std::string_view name, std::string_view help, uint64_t v);
    void gauge(std::string_view name, std::string_view help, int64_t v);
    void seconds(std::string_view name, std::string_view help, double seconds);  // a counter
    // A label value with backslash, quote and newline escaped, in quotes.
    static std::string label(std::string_view v);
    const std::string& text() const { return out_; }

private:
    std::string out_;
};

// "host:port" or "[v6]:port" (host empty: all interfaces, 0.0.0.0). Throws tessera::Error
// naming `flag` when malformed.
std::pair<std::string, int> parseHostPort(const std::string& listen, const std::string& flag);

class MetricsServer {
public:
    // `listen` is HOST:PORT (HOST may be empty or a bracketed IPv6 address; PORT 0 picks a
    // free one). Throws tessera::Error when the address is malformed or cannot be bound.
    // `render` is called on the server's thread for every scrape.
    MetricsServer(const std::string& listen, std::function<std::string()> render,
                  const std::string& program);
    ~MetricsServer();
    // The address actually bound, HOST:PORT.
    const std::string& address() const { return address_; }

private:
    std::unique_ptr<httplib::Server> server_;
    std::thread thread_;
    std::atomic<bool> finished_{false};
    std::string address_;
};

}  // namespace tessera::farm
