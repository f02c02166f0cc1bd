// A done job's final merge state (final.bin, what `tessera extend` goes on from) is kept for
// a while and within the ended jobs' byte budget: it goes before any whole job does.
#include <filesystem>
#include <string>

#include "hostile_fixture.h"

namespace tessera::coord::testing {
namespace {

class FinalStateRetention : public HostileTest {
protected:
    std::string doneJob(const std::string& worker) {
        const std::string id = submitOk(spec(2));
        renderAll(worker);
        EXPECT_TRUE(eventually([&] { return job(id).state() == v1::JOB_STATE_DONE; }));
        EXPECT_TRUE(eventually([&] { return std::filesystem::exists(finalOf(id)); }))
            << "a done job keeps its final merge state";
        return id;
    }
    std::filesystem::path finalOf(const std::string& id) const {
        return dir_ / "jobs" / id / "final.bin";
    }
    grpc::Status extend(const std::string& id, uint64_t spp) {
        v1::ExtendJobRequest r;
        r.set_job_id(id);
        r.set_spp(spp);
        v1::ExtendJobReply rep;
        auto c = ctx();
        return client_->ExtendJob(c.get(), r, &rep);
    }
};

TEST_F(FinalStateRetention, AFinalStateGoesAfterTheExtensionWindowAndTheJobStays) {
    opts_.retention.extendSeconds = 0.5;
    start();
    const std::string w = registerWorker("w");
    const std::string id = doneJob(w);
    ASSERT_TRUE(eventually([&] { return !std::filesystem::exists(finalOf(id)); }))
        << "the final state outlived --extend-seconds";
    EXPECT_EQ(job(id).state(), v1::JOB_STATE_DONE);
    EXPECT_TRUE(std::filesystem::exists(dir_ / "results" / (id + ".exr")));
    const grpc::Status st = extend(id, 4);
    EXPECT_EQ(st.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
    EXPECT_NE(st.error_message().find("--extend-seconds"), std::string::npos) << st.error_message();
}

TEST_F(FinalStateRetention, FinalStatesGoBeforeWholeJobsWhenTheBytesRunOut) {
    opts_.retention.extendSeconds = 1e9;  // only the byte limit drops it
    start();
    const std::string w = registerWorker("w");
    const std::string a = doneJob(w);
    const uintmax_t finalBytes = std::filesystem::file_size(finalOf(a));
    stop();
    // Room for two jobs without their final states, not for two with them.
    opts_.retention.maxBytes = uint64_t(finalBytes) + finalBytes / 2;
    start();
    const std::string w2 = registerWorker("w2");
    const std::string b = doneJob(w2);
    ASSERT_TRUE(eventually([&] { return !std::filesystem::exists(finalOf(a)); }))
        << "the older final state was kept beyond --max-ended-bytes";
    EXPECT_EQ(job(a).state(), v1::JOB_STATE_DONE) << "a whole job went before a final state";
    EXPECT_EQ(job(b).state(), v1::JOB_STATE_DONE);
    EXPECT_TRUE(std::filesystem::exists(finalOf(b)));
    EXPECT_TRUE(extend(b, 4).ok());
}

}  // namespace
}  // namespace tessera::coord::testing
