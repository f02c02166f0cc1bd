#include "tessera/farm/metrics_server.h"

#include <fmt/format.h>
#include <httplib.h>

#include <chrono>

#include "tessera/error.h"

namespace tessera::farm {

void PrometheusText::family(std::string_view name, std::string_view type, std::string_view help) {
    out_ += fmt::format("# HELP {} {}\n# TYPE {} {}\n", name, help, name, type);
}

void PrometheusText::sample(std::string_view name, std::string_view labels,
                            std::string_view value) {
    if (labels.empty())
        out_ += fmt::format("{} {}\n", name, value);
    else
        out_ += fmt::format("{}{{{}}} {}\n", name, labels, value);
}

void PrometheusText::counter(std::string_view name, std::string_view help, uint64_t v) {
    family(name, "counter", help);
    sample(name, "", std::to_string(v));
}

void PrometheusText::gauge(std::string_view name, std::string_view help, int64_t v) {
    family(name, "gauge", help);
    sample(name, "", std::to_string(v));
}

void PrometheusText::seconds(std::string_view name, std::string_view help, double seconds) {
    family(name, "counter", help);
    sample(name, "", fmt::format("{:.6f}", seconds));
}

std::string PrometheusText::label(std::string_view v) {
    std::string out = "\"";
    for (char c : v) {
        if (c == '\n') {
            out += "\\n";
            continue;
        }
        if (c == '\\' || c == '"') out += '\\';
        out += c;
    }
    return out + "\"";
}

std::pair<std::string, int> parseHostPort(const std::string& listen, const std::string& flag) {
    size_t colon = listen.rfind(':');
    if (colon == std::string::npos)
        throwError("{} '{}': expected HOST:PORT (for example 0.0.0.0:9464)", flag, listen);
    std::string host = listen.substr(0, colon), portText = listen.substr(colon + 1);
    if (host.size() >= 2 && host.front() == '[' && host.back() == ']')
        host = host.substr(1, host.size() - 2);
    if (host.empty()) host = "0.0.0.0";
    int port = -1;
    try {
        size_t used = 0;
        port = std::stoi(portText, &used);
        if (used != portText.size()) port = -1;
    } catch (const std::exception&) {
    }
    if (port < 0 || port > 65535)
        throwError("{} '{}': '{}' is not a port number", flag, listen, portText);
    return {host, port};
}

MetricsServer::MetricsServer(const std::string& listen, std::function<std::string()> render,
                             const std::string& program)
    : server_(std::make_unique<httplib::Server>()) {
    auto [host, port] = parseHostPort(listen, "--metrics-listen");
    // Scrapes are rare and tiny: two HTTP threads, not one per core.
    server_->new_task_queue = [] { return new httplib::ThreadPool(2); };
    server_->Get("/metrics",
                 [render = std::move(render)](const httplib::Request&, httplib::Response& res) {
                     res.set_content(render(), "text/plain; version=0.0.4; charset=utf-8");
                 });
    server_->Get("/", [banner = program + ": metrics at /metrics\n"](const httplib::Request&,
                                                                     httplib::Response& res) {
        res.set_content(banner, "text/plain");
    });
    if (port == 0) {
        port = server_->bind_to_any_port(host);
        if (port < 0) throwError("--metrics-listen '{}': cannot bind", listen);
    } else if (!server_->bind_to_port(host, port)) {
        throwError("--metrics-listen '{}': cannot bind (address in use or not local?)", listen);
    }
    address_ = (host.find(':') != std::string::npos ? "[" + host + "]" : host) + ":" +
               std::to_string(port);
    thread_ = std::thread([this] {
        server_->listen_after_bind();
        finished_ = true;
    });
}

MetricsServer::~MetricsServer() {
    // stop() is a no-op until the listen loop runs: wait for it, or for its early end.
    while (!server_->is_running() && !finished_)
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
    server_->stop();
    if (thread_.joinable()) thread_.join();
}

}  // namespace tessera::farm
