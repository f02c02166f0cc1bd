#include "services.h"

#include <fmt/format.h>
#include <grpc/support/log.h>
#include <grpcpp/health_check_service_interface.h>
#include <spdlog/spdlog.h>

#include <atomic>
#include <cerrno>
#include <cstdlib>
#include <fstream>
#include <map>

#include "tessera/error.h"
#include "tessera/farm/utf8.h"

namespace tessera::coord {

using grpc::ServerContext;
using grpc::Status;
using grpc::StatusCode;

namespace {

void appendVarint(std::string* out, uint64_t v) {
    do {
        char b = char(v & 0x7f);
        v >>= 7;
        if (v) b = char(b | 0x80);
        out->push_back(b);
    } while (v);
}

template <class F>
Status guarded(const char* rpc, F&& f) {
    return guardedCall(rpc, std::forward<F>(f));
}

}  // namespace

Status answered(const Status& s) {
    if (s.ok() || !s.error_details().empty()) return s;
    // google.rpc.Status: code (field 1, varint) and message (field 2, UTF-8 text).
    const std::string msg = farm::toValidUtf8(s.error_message());
    std::string details;
    details.push_back(0x08);
    appendVarint(&details, uint64_t(s.error_code()));
    details.push_back(0x12);
    appendVarint(&details, msg.size());
    details += msg;
    return Status(s.error_code(), s.error_message(), details);
}

Status guardedCall(const char* rpc, const std::function<Status()>& f) {
    try {
        return answered(f());
    } catch (const std::exception& e) {
        spdlog::error("event=rpc-failed rpc={} error=\"{}\"", rpc, e.what());
        return answered(Status(StatusCode::INTERNAL, fmt::format("{} failed: {}", rpc, e.what())));
    }
}

Status checkPageToken(const std::string& token) {
    // A token is the submission order of a page's last job (Views::listJobs).
    if (token.empty()) return Status::OK;
    if (token.size() <= 20 && token.find_first_not_of("0123456789") == std::string::npos) {
        errno = 0;
        std::strtoull(token.c_str(), nullptr, 10);
        if (errno == 0) return Status::OK;  // else beyond 64 bits
    }
    return Status(StatusCode::INVALID_ARGUMENT,
                  fmt::format("page_token '{}' is not valid: pass the next_page_token of the "
                              "previous page, or none for the first",
                              tessera::printable(token, 40)));
}

Status ClientServiceImpl::mayChange(const grpc::ServerContext* ctx, const std::string& id,
                                    std::string* owner) {
    v1::JobInfo info;
    if (!c_.getJob(id, &info).ok()) return Status::OK;
    if (owner) *owner = info.owner();
    return Authenticator::mayChange(auth_.caller(ctx), info.owner(), id);
}

Status ClientServiceImpl::FindMissingBlobs(ServerContext* ctx,
                                           const v1::FindMissingBlobsRequest* req,
                                           v1::FindMissingBlobsReply* out) {
    return guarded("FindMissingBlobs", [&]() -> Status {
        if (Status a = auth_.check(ctx, Role::Client); !a.ok()) return a;
        for (const auto& d : req->digests()) {
            if (!isValidSha256Hex(d.sha256()))
                return Status(
                    StatusCode::INVALID_ARGUMENT,
                    fmt::format("'{}' is not a SHA-256 hex digest", d.sha256().substr(0, 80)));
            // Held first: garbage collection either spares it or has removed it already.
            c_.holdBlob(farm::fromProto(d));
            if (!c_.blobs().has(farm::fromProto(d))) *out->add_missing() = d;
        }
        return Status::OK;
    });
}

Status ClientServiceImpl::UploadBlobs(ServerContext* ctx,
                                      grpc::ServerReader<v1::UploadBlobsRequest>* r,
                                      v1::UploadBlobsReply* out) {
    return guarded("UploadBlobs", [&]() -> Status {
        if (Status a = auth_.check(ctx, Role::Client); !a.ok()) return a;
        v1::UploadBlobsRequest msg;
        std::unique_ptr<farm::BlobDir::Writer> cur;
        Digest curDigest;
        uint64_t total = 0;
        try {
            while (r->Read(&msg)) {
                Digest d = farm::fromProto(msg.digest());
                if (!cur || !(d == curDigest)) {
                    if (d.size > c_.options().limits.maxBlobBytes)
                        return Status(
                            StatusCode::RESOURCE_EXHAUSTED,
                            fmt::format("blob {} has {} bytes; the limit is {} "
                                        "(--max-blob-bytes)",
                                        d.str(), d.size, c_.options().limits.maxBlobBytes));
                    if (cur)
                        return Status(
                            StatusCode::INVALID_ARGUMENT,
                            fmt::format("blob {} ended after {} of {} bytes", curDigest.str(),
                                        cur->received(), curDigest.size));
                    cur = std::make_unique<farm::BlobDir::Writer>(c_.blobs(), d);
                    curDigest = d;
                }
                cur->append(msg.data());
                total += msg.data().size();
                if (cur->complete()) {
                    cur->commit();
                    c_.blobStored(d);
                    spdlog::info("event=blob-stored digest={}", d.str());
                    *out->add_stored() = msg.digest();
                    cur.reset();
                }
            }
        } catch (const Error& e) {
            return Status(StatusCode::INVALID_ARGUMENT, e.what());
        }
        if (cur)
            return Status(StatusCode::INVALID_ARGUMENT,
                          fmt::format("blob {} ended after {} of {} bytes", curDigest.str(),
                                      cur->received(), curDigest.size));
        out->set_bytes_received(total);
        return Status::OK;
    });
}

Status ClientServiceImpl::SubmitJob(ServerContext* ctx, const v1::SubmitJobRequest* req,
                                    v1::SubmitJobReply* out) {
    return guarded("SubmitJob", [&]() -> Status {
        if (Status a = auth_.check(ctx, Role::Client); !a.ok()) return a;
        std::string id;
        Status s = c_.submit(req->spec(), &id, auth_.clientId(ctx));
        if (s.ok()) out->set_job_id(id);
        return s;
    });
}

Status ClientServiceImpl::GetJob(ServerContext* ctx, const v1::GetJobRequest* req,
                                 v1::GetJobReply* out) {
    return guarded("GetJob", [&]() -> Status {
        if (Status a = auth_.check(ctx, Role::Client); !a.ok()) return a;
        return c_.getJob(req->job_id(), out->mutable_job());
    });
}

Status ClientServiceImpl::ListJobs(ServerContext* ctx, const v1::ListJobsRequest* req,
                                   v1::ListJobsReply* out) {
    return guarded("ListJobs", [&]() -> Status {
        if (Status a = auth_.check(ctx, Role::Client); !a.ok()) return a;
        if (Status t = checkPageToken(req->page_token()); !t.ok()) return t;
        std::string next;
        for (auto& j : c_.listJobs(req->page_size(), req->page_token(), &next))
            *out->add_jobs() = std::move(j);
        out->set_next_page_token(next);
        return Status::OK;
    });
}

Status ClientServiceImpl::WatchJob(ServerContext* ctx, const v1::WatchJobRequest* req,
                                   grpc::ServerWriter<v1::WatchJobReply>* w) {
    return guarded("WatchJob", [&]() -> Status {
        if (Status a = auth_.check(ctx, Role::Client); !a.ok()) return a;
        uint64_t after = req->from_sequence();
        for (;;) {
            if (ctx->IsCancelled()) return Status::CANCELLED;
            std::vector<v1::WatchJobReply> evs;
            bool ended = false;
            Status s = c_.waitEvents(req->job_id(), after,
                                     Coordinator::Clock::now() + std::chrono::milliseconds(500),
                                     &evs, &ended);
            if (!s.ok()) return s;
            // The events of one wait go out together: all but the last may wait in gRPC's
            // buffer, so that a burst of merges costs one write to the socket, not one each.
            for (size_t i = 0; i < evs.size(); ++i) {
                after = evs[i].sequence();
                grpc::WriteOptions o;
                if (i + 1 < evs.size()) o.set_buffer_hint();
                if (!w->Write(evs[i], o)) return Status::CANCELLED;
            }
            if (ended) return Status::OK;
        }
    });
}

Status ClientServiceImpl::CancelJob(ServerContext* ctx, const v1::CancelJobRequest* req,
                                    v1::CancelJobReply* out) {
    return guarded("CancelJob", [&]() -> Status {
        if (Status a = auth_.check(ctx, Role::Client); !a.ok()) return a;
        if (Status o = mayChange(ctx, req->job_id()); !o.ok()) return o;
        v1::JobState st;
        Status s = c_.cancel(req->job_id(), &st);
        if (s.ok()) out->set_state(st);
        return s;
    });
}

Status ClientServiceImpl::FetchResult(ServerContext* ctx, const v1::FetchResultRequest* req,
                                      grpc::ServerWriter<v1::FetchResultReply>* w) {
    return guarded("FetchResult", [&]() -> Status {
        if (Status a = auth_.check(ctx, Role::Client); !a.ok()) return a;
        if (!v1::ResultFormat_IsValid(req->format()))
            return Status(StatusCode::INVALID_ARGUMENT,
                          fmt::format("format {} is not a result format (0: EXR, 1: PNG)",
                                      int(req->format())));
        std::string bytes;
        uint64_t spp = 0;
        bool final = false;
        Status s = c_.result(req->job_id(), req->partial(), req->format(), &bytes, &spp, &final);
        if (!s.ok()) return s;
        size_t off = 0;
        do {
            v1::FetchResultReply r;
            size_t n = std::min(kChunkBytes, bytes.size() - off);
            r.set_data(bytes.substr(off, n));
            if (off == 0) {
                r.set_spp_reached(spp);
                r.set_final(final);
            }
            off += n;
            if (!w->Write(r)) return Status::CANCELLED;
        } while (off < bytes.size());
        return Status::OK;
    });
}

Status ClientServiceImpl::ListWorkers(ServerContext* ctx, const v1::ListWorkersRequest*,
                                      v1::ListWorkersReply* out) {
    return guarded("ListWorkers", [&]() -> Status {
        if (Status a = auth_.check(ctx, Role::Client); !a.ok()) return a;
        for (auto& w : c_.listWorkers()) *out->add_workers() = std::move(w);
        return Status::OK;
    });
}

Status ClientServiceImpl::GetConvergenceLog(ServerContext* ctx,
                                            const v1::GetConvergenceLogRequest* req,
                                            v1::GetConvergenceLogReply* out) {
    return guarded("GetConvergenceLog", [&]() -> Status {
        if (Status a = auth_.check(ctx, Role::Client); !a.ok()) return a;
        return c_.convergenceLog(req->job_id(), out->mutable_csv());
    });
}

Status WorkerServiceImpl::RegisterWorker(ServerContext* ctx, const v1::RegisterWorkerRequest* req,
                                         v1::RegisterWorkerReply* out) {
    return guarded("RegisterWorker", [&]() -> Status {
        if (Status a = auth_.check(ctx, Role::Worker); !a.ok()) return a;
        return c_.registerWorker(*req, out);
    });
}

Status WorkerServiceImpl::LeaseWork(ServerContext* ctx, const v1::LeaseWorkRequest* req,
                                    v1::LeaseWorkReply* out) {
    return guarded("LeaseWork", [&]() -> Status {
        if (Status a = auth_.check(ctx, Role::Worker); !a.ok()) return a;
        auto wait = std::chrono::milliseconds(req->wait_ms());
        // Never hold a lease past the caller's own deadline: it would be lost in transit.
        auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
            ctx->deadline() - std::chrono::system_clock::now());
        if (left < wait + std::chrono::milliseconds(500))
            wait = std::max(std::chrono::milliseconds(0), left - std::chrono::milliseconds(500));
        return c_.lease(req->worker_id(), wait, out, req->max_units());
    });
}

Status WorkerServiceImpl::Heartbeat(ServerContext* ctx, const v1::HeartbeatRequest* req,
                                    v1::HeartbeatReply* out) {
    return guarded("Heartbeat", [&]() -> Status {
        if (Status a = auth_.check(ctx, Role::Worker); !a.ok()) return a;
        return c_.heartbeat(*req, out);
    });
}

Status WorkerServiceImpl::CompleteWork(ServerContext* ctx, const v1::CompleteWorkRequest* req,
                                       v1::CompleteWorkReply* out) {
    return guarded("CompleteWork", [&]() -> Status {
        if (Status a = auth_.check(ctx, Role::Worker); !a.ok()) return a;
        return c_.complete(*req, out);
    });
}

Status WorkerServiceImpl::FetchBlob(ServerContext* ctx, const v1::FetchBlobRequest* req,
                                    grpc::ServerWriter<v1::FetchBlobReply>* w) {
    return guarded("FetchBlob", [&]() -> Status {
        if (Status a = auth_.check(ctx, Role::Worker); !a.ok()) return a;
        Digest d = farm::fromProto(req->digest());
        // Guides are held in memory by the jobs that train them.
        if (std::shared_ptr<const std::string> guide = c_.guideBlob(d)) {
            for (size_t at = 0; at < guide->size() || at == 0; at += kChunkBytes) {
                v1::FetchBlobReply r;
                r.set_data(guide->substr(at, kChunkBytes));
                if (!w->Write(r)) return Status::CANCELLED;
                if (guide->empty()) break;
            }
            return Status::OK;
        }
        // A reference is refused as if absent: a worker has no use for it.
        if (!c_.blobs().has(d) || !c_.workersMayFetch(d))
            return Status(StatusCode::NOT_FOUND, fmt::format("no blob {}", d.str()));
        std::ifstream in(c_.blobs().pathOf(d), std::ios::binary);
        if (!in) return Status(StatusCode::INTERNAL, fmt::format("cannot read blob {}", d.str()));
        std::string buf(kChunkBytes, '\0');
        uint64_t sent = 0;
        do {
            in.read(buf.data(), std::streamsize(buf.size()));
            size_t n = size_t(in.gcount());
            v1::FetchBlobReply r;
            r.set_data(buf.substr(0, n));
            sent += n;
            if (!w->Write(r)) return Status::CANCELLED;
        } while (in && sent < d.size);
        return Status::OK;
    });
}

namespace {

// gRPC's own log lines go to spdlog, in the coordinator's format. While the port is being
// bound they are debug lines: a failed bind is reported once, by the caller, in one line
// (gRPC's is a multi-line dump of nested statuses).
std::atomic<bool> gBinding{false};

void grpcLog(gpr_log_func_args* a) {
    auto level = a->severity == GPR_LOG_SEVERITY_ERROR  ? spdlog::level::err
                 : a->severity == GPR_LOG_SEVERITY_INFO ? spdlog::level::info
                                                        : spdlog::level::debug;
    if (gBinding.load()) level = spdlog::level::debug;
    spdlog::log(level, "event=grpc file={}:{} message=\"{}\"", a->file, a->line,
                tessera::printable(a->message, 2000));
}

}  // namespace

std::unique_ptr<CoordinatorServer> startServer(Coordinator& c, const std::string& listen,
                                               const Authenticator& auth, const ServerTls& tls) {
    gpr_set_log_function(grpcLog);
    auto s = std::make_unique<CoordinatorServer>();
    s->client = std::make_unique<ClientServiceImpl>(c, auth);
    s->worker = std::make_unique<WorkerServiceImpl>(c, auth);
    grpc::EnableDefaultHealthCheckService(true);
    grpc::ServerBuilder b;
    // gRPC sets SO_REUSEPORT by default, which lets a second coordinator bind the same port
    // and take a share of the calls: a port in use must be an error.
    b.AddChannelArgument(GRPC_ARG_ALLOW_REUSEPORT, 0);
    // A handler thread that finds more idle pollers than this exits, and a new one is
    // started at the next burst: with gRPC's default of 2, a fleet's steady stream of
    // results makes the server create and end threads all the time. Idle pollers cost a
    // stack each and wait on a futex.
    b.SetSyncServerOption(grpc::ServerBuilder::SyncServerOption::MAX_POLLERS, 32);
    b.AddListeningPort(listen, serverCredentials(tls), &s->port);
    b.SetMaxReceiveMessageSize(int(c.options().maxMessageBytes));
    b.SetMaxSendMessageSize(farm::kMaxMessageBytes);
    b.RegisterService(s->client.get());
    b.RegisterService(s->worker.get());
    gBinding = true;
    s->server = b.BuildAndStart();
    gBinding = false;
    if (!s->server || s->port == 0)
        throwError(
            "cannot listen on {}: the port is in use (another coordinator?) or the "
            "address is not one of this host's",
            listen);
    auto* health = s->server->GetHealthCheckService();
    health->SetServingStatus(true);
    health->SetServingStatus(v1::ClientService::service_full_name(), true);
    health->SetServingStatus(v1::WorkerService::service_full_name(), true);
    return s;
}

}  // namespace tessera::coord
