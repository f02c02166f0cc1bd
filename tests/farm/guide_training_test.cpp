// A path_guided job's training across the farm (coordinator/src/guide_training.h), in-process:
// training units before the image's, one guide per iteration shipped as a blob, statistics
// counted once, and hostile statistics refused as a failed attempt of their worker.
#include "guide_training.h"

#include <gtest/gtest.h>

#include <thread>

#include "coordinator_fixture.h"
#include "spec_check.h"
#include "tessera/render/guiding/guide_config.h"
#include "tessera/render/guiding/guide_wire.h"

namespace tessera::coord::testing {
namespace {

class GuideTrainingTest : public CoordinatorTest {
protected:
    static inline const std::string kGuidedScene =
        "<scene>\n  <integrator type=\"path_guided\">\n    <integer name=\"trainingSpp\" "
        "value=\"1\"/>\n  </integrator>\n  <camera type=\"perspective\">\n    <rfilter "
        "type=\"box\"/>\n  </camera>\n</scene>\n";

    // A 64x32 job (2 tiles of 32) of `spp` of the scene `xml`; 64 spp train in iterations
    // of 1, 2 and 4 spp. *st: the submission's status.
    std::string submitScene(const std::string& xml, uint64_t spp, grpc::Status* st) {
        const Digest d = digestOf(xml);
        c_->blobs().put(d, xml);
        v1::JobSpec s;
        s.mutable_manifest()->mutable_scene()->set_path("guided.xml");
        *s.mutable_manifest()->mutable_scene()->mutable_digest() = farm::toProto(d);
        s.set_width(64);
        s.set_height(32);
        s.set_spp(spp);
        s.set_pass_spp(spp / 4);
        s.set_tile_size(32);
        s.set_integrator_name("path_guided");
        std::string id;
        *st = c_->submit(s, &id);
        return id;
    }
    std::string submitGuided(uint64_t spp = 64, const std::string& xml = kGuidedScene) {
        grpc::Status st;
        std::string id = submitScene(xml, spp, &st);
        EXPECT_TRUE(st.ok()) << st.error_message();
        return id;
    }

    // The guide unit `u` renders with, as a worker loads it.
    Guide guideOf(const v1::WorkUnit& u) {
        if (!u.guide().has_digest()) return Guide::first();
        auto blob = c_->guideBlob(farm::fromProto(u.guide().digest()));
        EXPECT_TRUE(blob) << "the unit's guide is not served";
        return loadGuide(blob ? *blob : std::string());
    }

    // What a worker's paths might record for training unit `u`: one record per pixel, at a
    // point of its own, towards +z.
    std::string statsFor(const v1::WorkUnit& u, uint64_t samples = 0) {
        const Guide g = guideOf(u);
        auto stats = GuideStats::next(g, GuideParams());
        const Rect r = farm::fromProto(u.tile());
        for (int y = r.y0; y < r.y1; ++y)
            for (int x = r.x0; x < r.x1; ++x)
                stats->record(Point3f(float(x), float(y), 0.0f), Vector3f(0, 0, 1), 1.0f);
        const uint64_t spp = u.sample_end() - u.sample_begin();
        return saveStats(*stats, u.guide().iteration(),
                         samples ? samples : uint64_t(r.area()) * spp);
    }

    v1::CompleteWorkReply send(const std::string& w, const v1::LeaseWorkReply& l,
                               const std::string& stats, const std::string& log = "") {
        v1::CompleteWorkRequest r;
        r.set_worker_id(w);
        r.set_lease_id(l.lease_id());
        r.set_guide_stats(stats);
        r.set_unit_log(log);
        v1::CompleteWorkReply rep;
        EXPECT_TRUE(c_->complete(r, &rep).ok());
        return rep;
    }

    // Leases and completes every unit of the current training iteration; returns its units.
    std::vector<v1::WorkUnit> trainIteration(const std::string& w) {
        std::vector<v1::WorkUnit> units;
        v1::LeaseWorkReply l;
        for (int k = 0; k < 2; ++k) {
            EXPECT_TRUE(lease(w, &l));
            EXPECT_TRUE(l.unit().guide().training());
            EXPECT_TRUE(send(w, l, statsFor(l.unit())).merged());
            units.push_back(l.unit());
        }
        return units;
    }
};

TEST_F(GuideTrainingTest, TrainsIterationByIterationBeforeTheImage) {
    start();
    const std::string job = submitGuided();
    const std::string w = worker("w", 1);
    EXPECT_EQ(info(job).training_iterations(), 3u);
    uint64_t first = 0;
    std::string lastDigest;
    for (uint32_t k = 0; k < 3; ++k) {
        const std::vector<v1::WorkUnit> units = trainIteration(w);
        for (const v1::WorkUnit& u : units) {
            EXPECT_EQ(u.guide().iteration(), k);
            // Iteration k renders samples of its own, after the earlier iterations'.
            EXPECT_EQ(u.sample_begin(), first);
            EXPECT_EQ(u.sample_end() - u.sample_begin(), uint64_t(1) << k);
            // The first renders with no guide; every later one with the one learnt before.
            EXPECT_EQ(u.guide().has_digest(), k > 0);
            if (k > 0) {
                EXPECT_NE(u.guide().digest().sha256(), lastDigest);
            }
        }
        if (k > 0) lastDigest = units[0].guide().digest().sha256();
        first += uint64_t(1) << k;
        EXPECT_EQ(info(job).training_iterations_done(), k + 1);
    }
    // Then the image's units, each with the last guide, and no training units any more.
    v1::LeaseWorkReply l;
    ASSERT_TRUE(lease(w, &l));
    EXPECT_FALSE(l.unit().guide().training());
    ASSERT_TRUE(l.unit().guide().has_digest());
    EXPECT_TRUE(c_->guideBlob(farm::fromProto(l.unit().guide().digest())));
    EXPECT_LT(l.unit().unit(), GuideTraining::kTrainingBit);
    EXPECT_TRUE(complete(w, l, 1.0f).merged());
    EXPECT_EQ(info(job).units_done(), 1u);
}

TEST(GuideTrainingMemory, AJobsTrainingCountsAgainstTheMemoryLimits) {
    v1::JobSpec s;
    s.set_width(64);
    s.set_height(32);
    s.set_spp(64);
    const uint64_t plain = jobMemoryBytes(s);
    s.mutable_guide()->set_max_guide_bytes(uint64_t(16) << 20);
    EXPECT_EQ(jobMemoryBytes(s), plain + 7 * (uint64_t(16) << 20));
}

// The facts of a job whose training GuideTrainingLearning drives by hand (trainingSpp 1,
// trainingBudget 0.125) and, in *params, the guide parameters they give.
v1::GuideFacts learningFacts(GuideParams* params = nullptr) {
    GuideParams p;
    p.spatialThreshold = 12000;
    p.directionalThreshold = 0.01f;
    p.maxBytes = size_t(16) << 20;
    if (params) *params = p;
    v1::GuideFacts f;
    f.set_training_spp(1);
    f.set_training_budget(0.125f);
    f.set_spatial_threshold(p.spatialThreshold);
    f.set_directional_threshold(double(p.directionalThreshold));
    f.set_max_guide_bytes(p.maxBytes);
    return f;
}
// Its image: 64x32 in 2 tiles of 32, at `spp`.
job::UnitLayout learningImage(uint64_t spp) {
    job::UnitLayout image;
    image.width = 64;
    image.height = 32;
    image.tileSize = 32;
    image.spp = spp;
    return image;
}

// Learning runs without the farm's lock: it is handed out once, and what it learnt is
// installed only while the training still waits for it.
TEST(GuideTrainingLearning, OnceAndOnlyIntoTheIterationItWasFor) {
    const v1::GuideFacts f = learningFacts();
    const job::UnitLayout image = learningImage(64);
    auto completeIteration = [&](GuideTraining& t) {
        while (t.hasPending()) {
            const uint32_t u = t.take();
            auto stats = GuideStats::next(Guide::first(), GuideParams());
            stats->record(Point3f(0, 0, 0), Vector3f(0, 0, 1), 1.0f);
            std::string why;
            bool complete = false;
            EXPECT_EQ(t.accept(u, saveStats(*stats, 0, 32 * 32), &why, &complete),
                      GuideTraining::Outcome::Taken)
                << why;
        }
    };
    GuideTraining t(f, image);
    EXPECT_FALSE(t.beginLearning());  // nothing complete yet
    completeIteration(t);
    std::optional<GuideTraining::Learning> l = t.beginLearning();
    ASSERT_TRUE(l);
    EXPECT_FALSE(t.beginLearning());  // handed out once
    EXPECT_FALSE(t.hasPending());     // and nothing leased meanwhile
    ASSERT_TRUE(t.install(*l, GuideTraining::learnGuide(*l)));
    EXPECT_EQ(t.iterationsDone(), 1u);
    EXPECT_TRUE(t.hasPending());
    EXPECT_FALSE(t.install(*l, GuideTraining::learnGuide(*l)));  // that iteration is over
    EXPECT_EQ(t.iterationsDone(), 1u);

    // A job that ends while its guide is learnt keeps nothing of it.
    GuideTraining ended(f, image);
    completeIteration(ended);
    l = ended.beginLearning();
    ASSERT_TRUE(l);
    ended.release();
    GuideTraining::Learnt late = GuideTraining::learnGuide(*l);  // its statistics still held
    EXPECT_FALSE(ended.install(*l, std::move(late)));
    EXPECT_EQ(ended.iterationsDone(), 0u);
}

// A guide that does not pay ends the training where the local trainer ends it: a schedule too
// short to reach kFirstJudged is judged at its last iteration, and the image then carries no
// guide; with minGain 0 the same statistics keep it.
TEST(GuideTrainingLearning, AShortTrainingIsJudgedAtItsLastIteration) {
    GuideParams params;
    v1::GuideFacts f = learningFacts(&params);
    const job::UnitLayout image = learningImage(32);  // iterations of 1 and 2 spp
    // Every unit's statistics, laid out from the guide it renders with, say that the BSDF
    // alone samples best: the guide gains nothing.
    auto trainIteration = [&](GuideTraining& t) {
        while (t.hasPending()) {
            const uint32_t u = t.take();
            v1::WorkUnit wu;
            t.describeUnit(u, &wu);
            Guide g = Guide::first();
            if (wu.guide().has_digest()) {
                auto blob = t.blob(farm::fromProto(wu.guide().digest()));
                ASSERT_TRUE(blob);
                g = loadGuide(*blob);
            }
            auto stats = GuideStats::next(g, params);
            for (int i = 0; i < 300; ++i) {
                stats->record(Point3f(0, 0, 0), Vector3f(0, 0, 1), 1.0f);
                stats->recordFraction(Point3f(0, 0, 0), 1.0f, 1.0f, 0.25f);
            }
            std::string why;
            bool complete = false;
            const uint64_t spp = wu.sample_end() - wu.sample_begin();
            ASSERT_EQ(t.accept(u, saveStats(*stats, wu.guide().iteration(), 32 * 32 * spp), &why,
                               &complete),
                      GuideTraining::Outcome::Taken)
                << why;
        }
        std::optional<GuideTraining::Learning> l = t.beginLearning();
        ASSERT_TRUE(l);
        ASSERT_TRUE(t.install(*l, GuideTraining::learnGuide(*l)));
    };
    for (const float minGain : {0.3f, 0.0f}) {
        f.set_min_gain(minGain);
        GuideTraining t(f, image);
        ASSERT_EQ(t.iterations(), 2u);
        trainIteration(t);  // the first renders with no guide learnt: not judged
        EXPECT_FALSE(t.guideLeftOut());
        EXPECT_FALSE(t.done());
        trainIteration(t);
        EXPECT_TRUE(t.done());
        EXPECT_EQ(t.iterationsDone(), 2u);
        EXPECT_EQ(t.guideLeftOut(), minGain > 0) << minGain;
        v1::WorkUnit wu;
        t.describeImageUnit(&wu);
        EXPECT_EQ(wu.guide().has_digest(), minGain == 0) << minGain;
    }
}

TEST_F(GuideTrainingTest, OtherIntegratorsCarryNoGuide) {
    start();
    submit(0, 4, 1);
    const std::string w = worker("w", 1);
    v1::LeaseWorkReply l;
    ASSERT_TRUE(lease(w, &l));
    EXPECT_FALSE(l.unit().has_guide());
    EXPECT_EQ(l.unit().ByteSizeLong(), [&] {
        v1::WorkUnit u = l.unit();
        u.clear_guide();
        return u.ByteSizeLong();
    }());
}

TEST_F(GuideTrainingTest, TheSceneSetsTheTrainingAndItsErrorsCarryTheLine) {
    start();
    // trainingSpp 4: 64 spp train 4 spp only (4 + 8 > 8).
    const std::string four =
        "<scene>\n  <integrator type=\"path_guided\">\n    <integer name=\"trainingSpp\" "
        "value=\"4\"/>\n  </integrator>\n</scene>\n";
    EXPECT_EQ(info(submitGuided(64, four)).training_iterations(), 1u);
    const std::string bad =
        "<scene>\n  <integrator type=\"path_guided\">\n    <integer name=\"trainingSpp\" "
        "value=\"0\"/>\n  </integrator>\n</scene>\n";
    grpc::Status st;
    submitScene(bad, 64, &st);
    EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_NE(st.error_message().find("guided.xml:3: integrator path_guided: property "
                                      "\"trainingSpp\""),
              std::string::npos)
        << st.error_message();
}

TEST_F(GuideTrainingTest, HostileStatisticsAreAFailedAttemptOfTheirWorker) {
    start();
    const std::string job = submitGuided();
    const std::string a = worker("a", 2), b = worker("b", 2);
    v1::LeaseWorkReply l0, l1;
    ASSERT_TRUE(lease(a, &l0));
    ASSERT_TRUE(lease(a, &l1));
    ASSERT_NE(l0.unit().unit(), l1.unit().unit());
    // Bytes that are no statistics at all; the worker's log of the attempt is kept.
    EXPECT_FALSE(send(a, l0, "not statistics", "rendered tile 0").merged());
    v1::GetUnitLogReply logs;
    ASSERT_TRUE(c_->unitLog(job, l0.unit().unit(), &logs).ok());
    ASSERT_EQ(logs.attempts_size(), 1);
    EXPECT_TRUE(logs.attempts(0).failed());
    EXPECT_EQ(logs.attempts(0).text(), "rendered tile 0");
    // A tile where statistics are due.
    EXPECT_FALSE(complete(a, l1, 1.0f).merged());
    // Statistics of the right shape whose sample count is not the unit's.
    v1::LeaseWorkReply l;
    ASSERT_TRUE(lease(b, &l));
    ASSERT_TRUE(l.unit().guide().training());
    const Rect r = farm::fromProto(l.unit().tile());
    v1::CompleteWorkReply rep = send(b, l, statsFor(l.unit(), uint64_t(r.area()) * 2));
    EXPECT_FALSE(rep.merged());
    EXPECT_NE(rep.note().find("sample"), std::string::npos) << rep.note();
    v1::JobInfo j = info(job);
    EXPECT_EQ(j.failed_attempts(), 3u);
    EXPECT_EQ(j.state(), v1::JOB_STATE_RUNNING) << j.error();
    // Nothing of them counted: both units are still to learn from.
    EXPECT_EQ(j.training_iterations_done(), 0u);
    for (int k = 0; k < 2; ++k) {
        ASSERT_TRUE(lease(b, &l));
        EXPECT_TRUE(send(b, l, statsFor(l.unit())).merged());
    }
    EXPECT_EQ(info(job).training_iterations_done(), 1u);
}

TEST_F(GuideTrainingTest, AUnitsStatisticsCountOnce) {
    start(100ms);
    const std::string job = submitGuided();
    const std::string a = worker("a", 1), b = worker("b", 1);
    v1::LeaseWorkReply la, lb;
    ASSERT_TRUE(lease(a, &la));
    const std::string stats = statsFor(la.unit());
    // a's lease expires; b renders the same unit and its result counts.
    std::this_thread::sleep_for(150ms);
    c_->expireLeases();
    ASSERT_TRUE(lease(b, &lb));
    ASSERT_EQ(lb.unit().unit(), la.unit().unit());
    EXPECT_TRUE(send(b, lb, stats).merged());
    // a's late result is dropped and counted as such, not added again, and no failure of a's.
    EXPECT_FALSE(send(a, la, stats).merged());
    EXPECT_EQ(info(job).duplicates_dropped(), 1u);
    EXPECT_EQ(info(job).training_iterations_done(), 0u);
    ASSERT_TRUE(lease(b, &lb));
    EXPECT_TRUE(send(b, lb, statsFor(lb.unit())).merged());
    EXPECT_EQ(info(job).training_iterations_done(), 1u);
    EXPECT_EQ(info(job).failed_attempts(), 0u);
}

TEST_F(GuideTrainingTest, StatisticsOfAnotherIterationAreRefused) {
    start();
    const std::string job = submitGuided();
    const std::string w = worker("w", 1);
    const std::vector<v1::WorkUnit> first = trainIteration(w);
    v1::LeaseWorkReply l;
    ASSERT_TRUE(lease(w, &l));
    EXPECT_EQ(l.unit().guide().iteration(), 1u);
    // Iteration 0's statistics of the same tile, for a unit of iteration 1.
    std::string old;
    for (const v1::WorkUnit& u : first)
        if (u.tile_index() == l.unit().tile_index()) old = statsFor(u);
    EXPECT_FALSE(send(w, l, old).merged());
    EXPECT_EQ(info(job).failed_attempts(), 1u);
    EXPECT_EQ(info(job).training_iterations_done(), 1u);
}

}  // namespace
}  // namespace tessera::coord::testing
