#include "sqlite_store.h"

#include <sqlite3.h>

#include <nlohmann/json.hpp>

#include "tessera/error.h"

namespace tessera::coord {

namespace {

constexpr int kSchemaVersion = 1;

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
    double colReal(int i) { return sqlite3_column_double(s_, i); }

private:
    sqlite3* db_;
    const std::filesystem::path& file_;
    sqlite3_stmt* s_ = nullptr;
};

}  // namespace

SqliteStateStore::SqliteStateStore(const std::filesystem::path& file) : file_(file) {
    if (sqlite3_open(file.c_str(), &db_) != SQLITE_OK) {
        std::string msg = db_ ? sqlite3_errmsg(db_) : "out of memory";
        sqlite3_close(db_);
        db_ = nullptr;
        throwError("cannot open the state database {}: {}", file.string(), msg);
    }
    sqlite3_busy_timeout(db_, 5000);
    try {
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
                       file.string(), version, kSchemaVersion);
        exec(R"(CREATE TABLE IF NOT EXISTS jobs (
                  id TEXT PRIMARY KEY, seq INTEGER NOT NULL, spec BLOB NOT NULL,
                  state INTEGER NOT NULL, error TEXT, submitted REAL, started REAL,
                  finished REAL, render_seconds REAL, result_exr TEXT, result_png TEXT,
                  duplicates INTEGER, failed_attempts INTEGER, worker_failures TEXT,
                  invalid_samples INTEGER, samples_total INTEGER, error_estimate REAL,
                  client TEXT))");
        exec(R"(CREATE TABLE IF NOT EXISTS unit_attempts (
                  job TEXT NOT NULL REFERENCES jobs(id), unit INTEGER NOT NULL,
                  attempts INTEGER NOT NULL, PRIMARY KEY (job, unit)))");
        exec(R"(CREATE TABLE IF NOT EXISTS workers (
                  id TEXT PRIMARY KEY, name TEXT, version TEXT, threads INTEGER,
                  memory_bytes INTEGER, last_seen REAL))");
        exec(R"(CREATE TABLE IF NOT EXISTS blobs (
                  sha256 TEXT NOT NULL, size INTEGER NOT NULL, stored REAL,
                  PRIMARY KEY (sha256, size)))");
        exec("INSERT OR REPLACE INTO meta VALUES ('schema_version', '1')");
    } catch (...) {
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

void SqliteStateStore::saveJob(const JobRecord& j) {
    std::lock_guard<std::mutex> g(mu_);
    Stmt s(db_, R"(INSERT OR REPLACE INTO jobs VALUES
                   (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15, ?16, ?17, ?18))",
           file_);
    s.text(1, j.id).i64(2, int64_t(j.seq)).blob(3, j.spec.SerializeAsString()).i64(4, j.state);
    s.text(5, j.error).real(6, j.submittedUnix).real(7, j.startedUnix).real(8, j.finishedUnix);
    s.real(9, j.renderSeconds).text(10, j.resultExr).text(11, j.resultPng);
    s.i64(12, j.duplicates).i64(13, j.failedAttempts);
    s.text(14, nlohmann::json(j.workerFailures).dump());
    s.i64(15, int64_t(j.invalidSamples)).i64(16, int64_t(j.samplesTotal)).real(17, j.errorEstimate);
    s.text(18, j.client);
    s.step();
}

void SqliteStateStore::saveUnitAttempts(const std::string& jobId, uint32_t unit, int attempts) {
    std::lock_guard<std::mutex> g(mu_);
    Stmt s(db_, "INSERT OR REPLACE INTO unit_attempts VALUES (?1, ?2, ?3)", file_);
    s.text(1, jobId).i64(2, unit).i64(3, attempts);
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
    Stmt q(db_, "SELECT * FROM jobs ORDER BY seq", file_);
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
        j.error = q.colText(4);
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
