#include "sqlite_store.h"

#include <spdlog/spdlog.h>
#include <sqlite3.h>

#include <nlohmann/json.hpp>

#include "tessera/error.h"
#include "tessera/farm/utf8.h"

namespace tessera::coord {

namespace {

// 2: jobs.priority and jobs.history, unit_attempts.failures; a version-1 file gains them.
constexpr int kSchemaVersion = 3;

// One prepared statement, finalized on every path out.
class Stmt {
public:
    Stmt(sqlite3* db, const char* sql, const std::filesystem::path& file) : db_(db), file_(file) {
        if (sqlite3_prepare_v2(db, sql, -1, &s_, nullptr) != SQLITE_OK)
            throwError("{}: {}", file_.string(), sqlite3_errmsg(db));
    }
    ~Stmt() { sqlite3_finalize(s_); }
    Stmt& text(int i, const std::string& v) {
        sqlite3_bind_text(s_, i, v.data(), int(v.size()), SQLITE_TRANSIENT);
        return *this;
    }
    Stmt& blob(int i, const std::string& v) {
        sqlite3_bind_blob(s_, i, v.data(), int(v.size()), SQLITE_TRANSIENT);
        return *this;
    }
    Stmt& i64(int i, int64_t v) {
        sqlite3_bind_int64(s_, i, v);
        return *this;
    }
    Stmt& real(int i, double v) {
        sqlite3_bind_double(s_, i, v);
        return *this;
    }
    // True while there is a row.
    bool step() {
        int rc = sqlite3_step(s_);
        if (rc == SQLITE_ROW) return true;
        if (rc == SQLITE_DONE) return false;
        throwError("{}: {}", file_.string(), sqlite3_errmsg(db_));
    }
    std::string colText(int i) {
        auto* p = reinterpret_cast<const char*>(sqlite3_column_blob(s_, i));
        return p ? std::string(p, size_t(sqlite3_column_bytes(s_, i))) : std::string();
    }
    int64_t colI64(int i) { return sqlite3_column_int64(s_, i); }
    bool isNull(int i) { return sqlite3_column_type(s_, i) == SQLITE_NULL; }
    double colReal(int i) { return sqlite3_column_double(s_, i); }

private:
    sqlite3* db_;
    const std::filesystem::path& file_;
    sqlite3_stmt* s_ = nullptr;
};

}  // namespace

SqliteStateStore::SqliteStateStore(const std::filesystem::path& file) : file_(file) {
    try {
        open(/*exclusive=*/false);
    } catch (const Error& e) {
        // A full (or failing) disk cannot take the shared-memory index of WAL mode. One
        // coordinator holds the folder (state_lock.h), so the index can live in its own memory
        // instead: the database opens, reads work, and writes fail (the coordinator runs
        // degraded) until space returns. No other process can read it meanwhile.
        const int code = db_ ? sqlite3_extended_errcode(db_) & 0xff : SQLITE_OK;
        if (db_) sqlite3_close(db_);
        db_ = nullptr;
        if (code != SQLITE_FULL && code != SQLITE_IOERR && code != SQLITE_CANTOPEN) throw;
        spdlog::warn(
            "event=state-database-exclusive file={} error=\"{}\": opened for this process "
            "alone; writes wait until the disk can take them",
            file.string(), e.what());
        open(/*exclusive=*/true);
    }
}

void SqliteStateStore::open(bool exclusive) {
    if (sqlite3_open(file_.c_str(), &db_) != SQLITE_OK) {
        std::string msg = db_ ? sqlite3_errmsg(db_) : "out of memory";
        sqlite3_close(db_);
        db_ = nullptr;
        throwError("cannot open the state database {}: {}", file_.string(), msg);
    }
    sqlite3_busy_timeout(db_, 5000);
    try {
        if (exclusive) exec("PRAGMA locking_mode=EXCLUSIVE");
        exec("PRAGMA journal_mode=WAL");
        exec("PRAGMA synchronous=NORMAL");
        exec("PRAGMA foreign_keys=ON");
        exec("CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT)");
        int version = 0;
        {
            Stmt q(db_, "SELECT value FROM meta WHERE key='schema_version'", file_);
            if (q.step()) version = std::stoi(q.colText(0));
        }
        if (version > kSchemaVersion)
            throwError("{} has schema version {}, this coordinator knows {}: use a newer one",
                       file_.string(), version, kSchemaVersion);
        exec(R"(CREATE TABLE IF NOT EXISTS jobs (
                  id TEXT PRIMARY KEY, seq INTEGER NOT NULL, spec BLOB NOT NULL,
                  state INTEGER NOT NULL, error TEXT, submitted REAL, started REAL,
                  finished REAL, render_seconds REAL, result_exr TEXT, result_png TEXT,
                  duplicates INTEGER, failed_attempts INTEGER, worker_failures TEXT,
                  invalid_samples INTEGER, samples_total INTEGER, error_estimate REAL,
                  client TEXT, priority INTEGER, history BLOB, estimate_reliability INTEGER))");
        exec(R"(CREATE TABLE IF NOT EXISTS unit_attempts (
                  job TEXT NOT NULL REFERENCES jobs(id), unit INTEGER NOT NULL,
                  attempts INTEGER NOT NULL, failures BLOB, PRIMARY KEY (job, unit)))");
        exec(R"(CREATE TABLE IF NOT EXISTS workers (
                  id TEXT PRIMARY KEY, name TEXT, version TEXT, threads INTEGER,
                  memory_bytes INTEGER, last_seen REAL))");
        exec(R"(CREATE TABLE IF NOT EXISTS blobs (
                  sha256 TEXT NOT NULL, size INTEGER NOT NULL, stored REAL,
                  PRIMARY KEY (sha256, size)))");
        if (version == 1) {
            exec("ALTER TABLE jobs ADD COLUMN priority INTEGER");
            exec("ALTER TABLE jobs ADD COLUMN history BLOB");
            exec("ALTER TABLE unit_attempts ADD COLUMN failures BLOB");
        }
        if (version == 1 || version == 2)
            exec("ALTER TABLE jobs ADD COLUMN estimate_reliability INTEGER");
        // Written only when it changes: a restart on a full disk writes nothing here.
        if (version != kSchemaVersion)
            exec("INSERT OR REPLACE INTO meta VALUES ('schema_version', '3')");
    } catch (...) {
        if (!exclusive) throw;  // the caller looks at db_'s error, then closes it
        sqlite3_close(db_);
        db_ = nullptr;
        throw;
    }
}

SqliteStateStore::~SqliteStateStore() {
    if (db_) sqlite3_close(db_);
}

void SqliteStateStore::exec(const char* sql) {
    char* err = nullptr;
    if (sqlite3_exec(db_, sql, nullptr, nullptr, &err) != SQLITE_OK) {
        std::string msg = err ? err : "unknown error";
        sqlite3_free(err);
        throwError("{}: {}", file_.string(), msg);
    }
}

namespace {

// The columns saveJob writes, ?2.. in this order after the id (?1).
constexpr const char* kJobUpdate = R"(UPDATE jobs SET state = ?2, error = ?3, submitted = ?4,
    started = ?5, finished = ?6, render_seconds = ?7, result_exr = ?8, result_png = ?9,
    duplicates = ?10, failed_attempts = ?11, worker_failures = ?12, invalid_samples = ?13,
    samples_total = ?14, error_estimate = ?15, client = ?16, priority = ?17,
    estimate_reliability = ?18 WHERE id = ?1)";
constexpr const char* kJobInsert = R"(INSERT INTO jobs (id, state, error, submitted, started,
    finished, render_seconds, result_exr, result_png, duplicates, failed_attempts,
    worker_failures, invalid_samples, samples_total, error_estimate, client, priority,
    estimate_reliability, seq, spec) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11,
    ?12, ?13, ?14, ?15, ?16, ?17, ?18, ?19, ?20))";

}  // namespace

void SqliteStateStore::saveJob(const JobRecord& j) {
    std::lock_guard<std::mutex> g(mu_);
    // The spec is only written with a new job: re-encoding it at every save would cost its
    // whole size each time, under the coordinator's lock.
    auto bind = [&](Stmt& s) {
        s.text(1, j.id).i64(2, j.state).text(3, j.error);
        s.real(4, j.submittedUnix).real(5, j.startedUnix).real(6, j.finishedUnix);
        s.real(7, j.renderSeconds).text(8, j.resultExr).text(9, j.resultPng);
        s.i64(10, j.duplicates).i64(11, j.failedAttempts);
        s.text(12, nlohmann::json(j.workerFailures).dump());
        s.i64(13, int64_t(j.invalidSamples)).i64(14, int64_t(j.samplesTotal));
        s.real(15, j.errorEstimate).text(16, j.client).i64(17, j.spec.priority());
        s.i64(18, j.estimateReliability);
    };
    {
        Stmt u(db_, kJobUpdate, file_);
        bind(u);
        u.step();
    }
    if (sqlite3_changes(db_) > 0) return;
    Stmt s(db_, kJobInsert, file_);
    bind(s);
    s.i64(19, int64_t(j.seq)).blob(20, j.spec.SerializeAsString());
    s.step();
}

void SqliteStateStore::saveJobSpec(const std::string& jobId, const v1::JobSpec& spec) {
    std::lock_guard<std::mutex> g(mu_);
    Stmt s(db_, "UPDATE jobs SET spec = ?2, priority = ?3 WHERE id = ?1", file_);
    s.text(1, jobId).blob(2, spec.SerializeAsString()).i64(3, spec.priority());
    s.step();
}

void SqliteStateStore::saveJobHistory(const std::string& jobId, const std::string& history) {
    std::lock_guard<std::mutex> g(mu_);
    Stmt s(db_, "UPDATE jobs SET history = ?2 WHERE id = ?1", file_);
    s.text(1, jobId).blob(2, history);
    s.step();
}

void SqliteStateStore::saveUnitAttempts(const std::string& jobId, uint32_t unit, int attempts) {
    std::lock_guard<std::mutex> g(mu_);
    Stmt s(db_, R"(INSERT INTO unit_attempts (job, unit, attempts) VALUES (?1, ?2, ?3)
                   ON CONFLICT (job, unit) DO UPDATE SET attempts = excluded.attempts,
                   failures = CASE WHEN excluded.attempts = 0 THEN NULL ELSE failures END)",
           file_);
    s.text(1, jobId).i64(2, unit).i64(3, attempts);
    s.step();
}

void SqliteStateStore::saveUnitFailures(const std::string& jobId, uint32_t unit,
                                        const std::string& failures) {
    std::lock_guard<std::mutex> g(mu_);
    Stmt s(db_, R"(INSERT INTO unit_attempts (job, unit, attempts, failures) VALUES (?1, ?2, 0, ?3)
                   ON CONFLICT (job, unit) DO UPDATE SET failures = excluded.failures)",
           file_);
    s.text(1, jobId).i64(2, unit).blob(3, failures);
    s.step();
}

void SqliteStateStore::saveWorker(const WorkerRecord& w) {
    std::lock_guard<std::mutex> g(mu_);
    Stmt s(db_, "INSERT OR REPLACE INTO workers VALUES (?1, ?2, ?3, ?4, ?5, ?6)", file_);
    s.text(1, w.id).text(2, w.name).text(3, w.version).i64(4, w.threads);
    s.i64(5, int64_t(w.memoryBytes)).real(6, w.lastSeenUnix);
    s.step();
}

void SqliteStateStore::saveBlob(const Digest& d, double storedUnix) {
    std::lock_guard<std::mutex> g(mu_);
    Stmt s(db_, "INSERT OR IGNORE INTO blobs VALUES (?1, ?2, ?3)", file_);
    s.text(1, d.sha256).i64(2, int64_t(d.size)).real(3, storedUnix);
    s.step();
}

void SqliteStateStore::deleteJob(const std::string& jobId) {
    std::lock_guard<std::mutex> g(mu_);
    exec("BEGIN");
    try {
        Stmt(db_, "DELETE FROM unit_attempts WHERE job = ?1", file_).text(1, jobId).step();
        Stmt(db_, "DELETE FROM jobs WHERE id = ?1", file_).text(1, jobId).step();
        exec("COMMIT");
    } catch (...) {
        exec("ROLLBACK");
        throw;
    }
}

void SqliteStateStore::deleteBlob(const std::string& sha256) {
    std::lock_guard<std::mutex> g(mu_);
    Stmt(db_, "DELETE FROM blobs WHERE sha256 = ?1", file_).text(1, sha256).step();
}

std::vector<JobRecord> SqliteStateStore::loadJobs() {
    std::lock_guard<std::mutex> g(mu_);
    Stmt q(db_, R"(SELECT id, seq, spec, state, error, submitted, started, finished,
                   render_seconds, result_exr, result_png, duplicates, failed_attempts,
                   worker_failures, invalid_samples, samples_total, error_estimate, client,
                   priority, history, estimate_reliability FROM jobs ORDER BY seq)",
           file_);
    std::vector<JobRecord> out;
    while (q.step()) {
        JobRecord j;
        j.id = q.colText(0);
        j.seq = uint64_t(q.colI64(1));
        if (!j.spec.ParseFromString(q.colText(2)))
            throwError("{}: the spec of job {} does not parse", file_.string(), j.id);
        auto st = int(q.colI64(3));
        if (!v1::JobState_IsValid(st))
            throwError("{}: job {} has an unknown state {}", file_.string(), j.id, st);
        j.state = v1::JobState(st);
        // Text written by an older version may not be valid UTF-8 (a message cut inside a
        // character): it is repaired here rather than breaking every listing.
        j.error = farm::toValidUtf8(q.colText(4));
        j.submittedUnix = q.colReal(5), j.startedUnix = q.colReal(6), j.finishedUnix = q.colReal(7);
        j.renderSeconds = q.colReal(8);
        j.resultExr = q.colText(9), j.resultPng = q.colText(10);
        j.duplicates = uint32_t(q.colI64(11)), j.failedAttempts = uint32_t(q.colI64(12));
        try {
            j.workerFailures =
                nlohmann::json::parse(q.colText(13)).get<std::map<std::string, int>>();
        } catch (const std::exception&) {
            throwError("{}: job {} has a malformed worker-failure record", file_.string(), j.id);
        }
        j.invalidSamples = uint64_t(q.colI64(14)), j.samplesTotal = uint64_t(q.colI64(15));
        j.errorEstimate = q.colReal(16);
        j.client = q.colText(17);
        if (!q.isNull(18)) j.spec.set_priority(int32_t(q.colI64(18)));
        j.history = q.colText(19);
        // Not known for a job saved before it was kept.
        const int64_t rel = q.isNull(20) ? 0 : q.colI64(20);
        j.estimateReliability = v1::EstimateReliability_IsValid(int(rel))
                                    ? v1::EstimateReliability(rel)
                                    : v1::ESTIMATE_RELIABILITY_UNSPECIFIED;
        out.push_back(std::move(j));
    }
    return out;
}

std::map<uint32_t, int> SqliteStateStore::loadUnitAttempts(const std::string& jobId) {
    std::lock_guard<std::mutex> g(mu_);
    Stmt q(db_, "SELECT unit, attempts FROM unit_attempts WHERE job = ?1", file_);
    q.text(1, jobId);
    std::map<uint32_t, int> out;
    while (q.step()) out[uint32_t(q.colI64(0))] = int(q.colI64(1));
    return out;
}

std::map<uint32_t, std::string> SqliteStateStore::loadUnitFailures(const std::string& jobId) {
    std::lock_guard<std::mutex> g(mu_);
    Stmt q(db_, "SELECT unit, failures FROM unit_attempts WHERE job = ?1 AND failures IS NOT NULL",
           file_);
    q.text(1, jobId);
    std::map<uint32_t, std::string> out;
    while (q.step()) out[uint32_t(q.colI64(0))] = q.colText(1);
    return out;
}

std::vector<WorkerRecord> SqliteStateStore::loadWorkers() {
    std::lock_guard<std::mutex> g(mu_);
    Stmt q(db_, "SELECT * FROM workers", file_);
    std::vector<WorkerRecord> out;
    while (q.step()) {
        WorkerRecord w;
        w.id = q.colText(0), w.name = q.colText(1), w.version = q.colText(2);
        w.threads = int(q.colI64(3));
        w.memoryBytes = uint64_t(q.colI64(4));
        w.lastSeenUnix = q.colReal(5);
        out.push_back(std::move(w));
    }
    return out;
}

uint64_t SqliteStateStore::blobCount() {
    std::lock_guard<std::mutex> g(mu_);
    Stmt q(db_, "SELECT COUNT(*) FROM blobs", file_);
    return q.step() ? uint64_t(q.colI64(0)) : 0;
}

}  // namespace tessera::coord
