// The dashboard's operator routes: a job's units, its EXR, pause, resume, extend, retry and
// delete, worker modes and blocklists (the CLI's `tessera units/pause/resume/extend/retry/
// delete/worker` over gRPC do the same).
#include <fmt/format.h>

#include <cstdlib>

#include "http_util.h"
#include "tessera/farm/common.h"
#include "tessera/farm/json.h"

namespace tessera::coord {

using json = nlohmann::json;
using grpc::Status;
using grpc::StatusCode;

namespace {

// A non-negative integer query parameter (absent: `dflt`); false when malformed.
bool uintParam(const httplib::Request& req, const char* name, uint32_t dflt, uint32_t* out) {
    *out = dflt;
    if (!req.has_param(name)) return true;
    const std::string v = req.get_param_value(name);
    char* end = nullptr;
    unsigned long n = std::strtoul(v.c_str(), &end, 10);
    if (v.empty() || *end || v[0] == '-' || n > 0xffffffffUL) return false;
    *out = uint32_t(n);
    return true;
}

}  // namespace

namespace {

// A job's units and its EXR.
void addJobReadRoutes(httplib::Server& svr, Coordinator& coord, const HttpGate& allowed) {
    using Req = const httplib::Request&;
    using Res = httplib::Response&;
    const std::string job = R"(/api/jobs/([A-Za-z0-9._-]+))";

    svr.Get(job + "/units", [&coord, allowed](Req req, Res res) {
        if (!allowed(req, res, HttpAccess::Read, "")) return;
        v1::ListUnitsRequest r;
        r.set_job_id(req.matches[1]);
        r.set_failed_only(req.has_param("failed") && req.get_param_value("failed") != "0");
        uint32_t offset = 0, limit = 0;
        if (!uintParam(req, "offset", 0, &offset) || !uintParam(req, "limit", 1000, &limit))
            return sendError(res, Status(StatusCode::INVALID_ARGUMENT,
                                         "offset and limit must be non-negative integers"));
        r.set_offset(offset);
        r.set_limit(limit);
        v1::ListUnitsReply out;
        if (Status s = coord.units(r, &out); !s.ok()) return sendError(res, s);
        json arr = json::array();
        for (const auto& u : out.units()) arr.push_back(farm::unitJson(u));
        sendJson(res, json{{"units", arr}, {"total", out.total()}});
    });

    // The final image once done, else what is merged so far (as `tessera fetch --partial`).
    svr.Get(job + "/image.exr", [&coord, allowed](Req req, Res res) {
        if (!allowed(req, res, HttpAccess::Read, "")) return;
        const std::string id = req.matches[1];
        std::string exr;
        uint64_t spp = 0;
        bool final = false;
        if (Status s = coord.result(id, true, v1::RESULT_FORMAT_EXR, &exr, &spp, &final); !s.ok())
            return sendError(res, s);
        res.set_header("Cache-Control", "no-store");
        res.set_header("X-Tessera-Spp", std::to_string(spp));
        res.set_header("Content-Disposition", fmt::format("attachment; filename=\"{}{}.exr\"", id,
                                                          final ? "" : "-partial"));
        res.set_content(exr, "image/x-exr");
    });
}

// Retry, pause, resume, extend and delete a job.
void addJobChangeRoutes(httplib::Server& svr, Coordinator& coord, const HttpGate& allowed) {
    using Req = const httplib::Request&;
    using Res = httplib::Response&;
    const std::string job = R"(/api/jobs/([A-Za-z0-9._-]+))";

    svr.Post(job + "/retry", [&coord, allowed](Req req, Res res) {
        if (!allowed(req, res, HttpAccess::ChangeJob, "")) return;
        v1::JobInfo info;
        if (Status s = coord.retry(req.matches[1], &info); !s.ok()) return sendError(res, s);
        sendJson(res, farm::jobJson(info));
    });

    svr.Post(job + "/pause", [&coord, allowed](Req req, Res res) {
        if (!allowed(req, res, HttpAccess::ChangeJob, "")) return;
        v1::JobInfo info;
        if (Status s = coord.pause(req.matches[1], &info); !s.ok()) return sendError(res, s);
        sendJson(res, farm::jobJson(info));
    });

    svr.Post(job + "/resume", [&coord, allowed](Req req, Res res) {
        if (!allowed(req, res, HttpAccess::ChangeJob, "")) return;
        v1::JobInfo info;
        if (Status s = coord.resume(req.matches[1], &info); !s.ok()) return sendError(res, s);
        sendJson(res, farm::jobJson(info));
    });

    // {"spp": N} and/or {"target_error": E}, as `tessera extend`.
    svr.Post(job + "/extend", [&coord, allowed](Req req, Res res) {
        if (!allowed(req, res, HttpAccess::ChangeJob, "")) return;
        json body = json::parse(req.body, nullptr, /*allow_exceptions=*/false);
        const bool sppOk =
            body.is_object() && (!body.contains("spp") || body["spp"].is_number_unsigned());
        const bool targetOk = body.is_object() &&
                              (!body.contains("target_error") || body["target_error"].is_number());
        if (!sppOk || !targetOk || (!body.contains("spp") && !body.contains("target_error")))
            return sendError(res, Status(StatusCode::INVALID_ARGUMENT,
                                         "the body must be {\"spp\": N} or {\"target_error\": E}"));
        const uint64_t spp = body.value("spp", uint64_t(0));
        const double target = body.value("target_error", 0.0);
        v1::JobInfo info;
        if (Status s = coord.extend(req.matches[1], spp, target, &info); !s.ok())
            return sendError(res, s);
        sendJson(res, farm::jobJson(info));
    });

    svr.Post(job + "/delete", [&coord, allowed](Req req, Res res) {
        if (!allowed(req, res, HttpAccess::ChangeJob, "")) return;
        v1::JobState before;
        if (Status s = coord.remove(req.matches[1], &before); !s.ok()) return sendError(res, s);
        sendJson(res, json{{"id", std::string(req.matches[1])},
                           {"deleted", true},
                           {"state", farm::stateName(before)}});
    });
}

// A worker's mode and blocklists.
void addWorkerRoutes(httplib::Server& svr, Coordinator& coord, const HttpGate& allowed) {
    using Req = const httplib::Request&;
    using Res = httplib::Response&;
    const std::string worker = R"(/api/workers/([A-Za-z0-9._-]+))";

    svr.Post(worker + "/mode", [&coord, allowed](Req req, Res res) {
        if (!allowed(req, res, HttpAccess::Write, "")) return;
        json body = json::parse(req.body, nullptr, /*allow_exceptions=*/false);
        static const std::map<std::string, v1::WorkerMode> modes{
            {"active", v1::WORKER_MODE_ACTIVE},
            {"drain", v1::WORKER_MODE_DRAIN},
            {"disabled", v1::WORKER_MODE_DISABLED}};
        auto m = body.is_object() && body.contains("mode") && body["mode"].is_string()
                     ? modes.find(body["mode"].get<std::string>())
                     : modes.end();
        if (m == modes.end())
            return sendError(res, Status(StatusCode::INVALID_ARGUMENT,
                                         "the body must be {\"mode\": \"active\" | \"drain\" | "
                                         "\"disabled\"}"));
        std::vector<v1::WorkerInfo> ws;
        if (Status s = coord.setWorkerMode(req.matches[1], m->second, &ws); !s.ok())
            return sendError(res, s);
        const double now = farm::nowUnix();
        json arr = json::array();
        for (const auto& w : ws) arr.push_back(farm::workerJson(w, now));
        sendJson(res, json{{"workers", arr}});
    });

    svr.Post(worker + "/clear-blocklist", [&coord, allowed](Req req, Res res) {
        if (!allowed(req, res, HttpAccess::Write, "")) return;
        json body = json::parse(req.body, nullptr, /*allow_exceptions=*/false);
        std::string jobId;
        if (body.is_object() && body.contains("job")) {
            if (!body["job"].is_string())
                return sendError(res,
                                 Status(StatusCode::INVALID_ARGUMENT, "\"job\" must be a job id"));
            jobId = body["job"].get<std::string>();
            // Naming a job changes its scheduling: its owner's call (as over gRPC).
            if (!allowed(req, res, HttpAccess::ChangeJob, jobId)) return;
        }
        std::vector<std::string> cleared;
        if (Status s = coord.clearBlocklist(req.matches[1], jobId, &cleared); !s.ok())
            return sendError(res, s);
        sendJson(res, json{{"id", std::string(req.matches[1])}, {"jobs", cleared}});
    });
}

}  // namespace

void addOperationRoutes(httplib::Server& svr, Coordinator& coord, const HttpGate& allowed) {
    addJobReadRoutes(svr, coord, allowed);
    addJobChangeRoutes(svr, coord, allowed);
    addWorkerRoutes(svr, coord, allowed);
}

}  // namespace tessera::coord
