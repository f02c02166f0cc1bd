// GET /api/jobs/ID/units/U/log: what the workers logged while rendering unit U (unit_logs.h),
// the JSON of `tessera units ID --log U --json`.
#include <cstdlib>

#include "http_util.h"
#include "tessera/farm/unit_log_json.h"

namespace tessera::coord {

void addUnitLogRoutes(httplib::Server& svr, Coordinator& coord, const HttpGate& allowed) {
    svr.Get(R"(/api/jobs/([A-Za-z0-9._-]+)/units/([0-9]{1,10})/log)",
            [&coord, allowed](const httplib::Request& req, httplib::Response& res) {
                if (!allowed(req, res, HttpAccess::Read, "")) return;
                const std::string id = req.matches[1];
                const unsigned long long unit =
                    std::strtoull(req.matches[2].str().c_str(), nullptr, 10);
                if (unit > 0xffffffffULL)
                    return sendError(res, grpc::Status(grpc::StatusCode::OUT_OF_RANGE,
                                                       "a unit is a number below 2^32"));
                v1::GetUnitLogReply out;
                if (grpc::Status s = coord.unitLog(id, uint32_t(unit), &out); !s.ok())
                    return sendError(res, s);
                sendJson(res, farm::unitLogJson(id, uint32_t(unit), out));
            });
}

}  // namespace tessera::coord
