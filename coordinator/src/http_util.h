// What the HTTP route files share: JSON answers and gRPC statuses as HTTP errors.
#pragma once

#include <grpcpp/support/status.h>
#include <httplib.h>

#include <functional>
#include <nlohmann/json.hpp>

#include "http_server.h"
#include "tessera/farm/json.h"

namespace tessera::coord {

inline int httpCode(grpc::StatusCode c) {
    switch (c) {
        case grpc::StatusCode::OK: return 200;
        case grpc::StatusCode::INVALID_ARGUMENT: return 400;
        case grpc::StatusCode::UNAUTHENTICATED: return 401;
        case grpc::StatusCode::PERMISSION_DENIED: return 403;
        case grpc::StatusCode::NOT_FOUND: return 404;
        case grpc::StatusCode::FAILED_PRECONDITION: return 409;
        case grpc::StatusCode::UNAVAILABLE: return 503;
        default: return 500;
    }
}

inline void sendJson(httplib::Response& res, const nlohmann::json& body, int code = 200) {
    res.status = code;
    res.set_header("Cache-Control", "no-store");
    // Stored text is kept valid UTF-8; should any slip through, it is replaced, not thrown on.
    res.set_content(body.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace),
                    "application/json");
}

inline void sendError(httplib::Response& res, const grpc::Status& s) {
    sendJson(res, nlohmann::json{{"error", s.error_message()}}, httpCode(s.error_code()));
}

// The access check every /api/ handler calls first; false: the answer is already sent. For
// HttpAccess::ChangeJob, `job` names the job (empty: the route's own, req.matches[1]).
using HttpGate = std::function<bool(const httplib::Request&, httplib::Response&, HttpAccess access,
                                    const std::string& job)>;

// Job and worker control and the unit list (http_ops.cpp): retry, delete, units, the EXR
// download, worker modes and blocklists.
void addOperationRoutes(httplib::Server& svr, Coordinator& coord, const HttpGate& allowed);
// The units' logs (http_unit_log.cpp): GET /api/jobs/ID/units/U/log.
void addUnitLogRoutes(httplib::Server& svr, Coordinator& coord, const HttpGate& allowed);

}  // namespace tessera::coord
