// A Prometheus scrape endpoint: GET /metrics on its own thread, serving whatever `render`
// returns (Prometheus text format 0.0.4). Shared by tessera-worker and tessera-coordinator
// (`--metrics-listen`).
#pragma once

#include <atomic>
#include <functional>
#include <memory>
#include <string>
#include <thread>

namespace httplib {
class Server;
}

namespace tessera::farm {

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
