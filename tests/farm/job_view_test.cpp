// What a job says of itself, without a coordinator: its JobInfo, events, tile statistics,
// result contract and EXR header follow its units.
#include <gtest/gtest.h>

#include <limits>

#include "job.h"

namespace tessera::coord {
namespace {

// 40 x 24 in tiles of 16 (3 x 2, the last column 8 wide), 8 spp in passes of 2.
Job makeJob(double targetError = 0) {
    Job j;
    j.rec.id = "job-t-1";
    v1::JobSpec& s = j.rec.spec;
    s.set_name("box");
    s.set_width(40);
    s.set_height(24);
    s.set_tile_size(16);
    s.set_spp(8);
    s.set_pass_spp(targetError > 0 ? 1 : 2);
    s.set_target_error(targetError);
    s.set_seed(7);
    j.units = UnitBook(unitLayoutOf(s), std::numeric_limits<uint64_t>::max());
    j.units.scheduleInitial();
    return j;
}

void mergeNext(Job& j, int n) {
    for (int i = 0; i < n; ++i) {
        const uint32_t u = j.units.take();
        ASSERT_TRUE(j.units.beginMerge(u));
        j.units.finishMerge(u);
    }
}

TEST(JobView, JobInfoCountsItsUnitsAndPasses) {
    Job j = makeJob();
    j.rec.state = v1::JOB_STATE_RUNNING;
    mergeNext(j, 8);  // pass 0 and two tiles of pass 1
    j.units.take();
    v1::JobInfo info;
    j.describe("disk full", &info);
    EXPECT_EQ(info.job_id(), "job-t-1");
    EXPECT_EQ(info.tiles(), 6u);
    EXPECT_EQ(info.passes(), 4u);
    EXPECT_EQ(info.units_total(), 24u);
    EXPECT_EQ(info.units_done(), 8u);
    EXPECT_EQ(info.units_leased(), 1u);
    EXPECT_EQ(info.passes_done(), 1u);
    EXPECT_EQ(info.spp_reached(), 2u);
    EXPECT_EQ(info.spp_max_reached(), 2u);
    EXPECT_EQ(info.storage_error(), "disk full");
    // An ended job does not blame the disk: nothing of it waits for it.
    j.rec.state = v1::JOB_STATE_DONE;
    v1::JobInfo done;
    j.describe("disk full", &done);
    EXPECT_EQ(done.storage_error(), "");
}

TEST(JobView, EventsNameTheirTileAndPass) {
    Job j = makeJob();
    mergeNext(j, 7);
    v1::WatchJobReply e = j.event(v1::EVENT_KIND_UNIT_DONE, "", "w-a", 7);
    EXPECT_EQ(e.tile(), 1u);
    EXPECT_EQ(e.pass(), 1u);
    EXPECT_EQ(e.units_done(), 7u);
    EXPECT_EQ(e.spp_reached(), 2u);
    EXPECT_EQ(e.worker(), "w-a");
}

TEST(JobView, TileStatsCountTheMergedPassesOfEachTile) {
    Job j = makeJob();
    mergeNext(j, 6 + 2);
    const std::vector<TileStat> t = j.tileStats();
    ASSERT_EQ(t.size(), 6u);
    EXPECT_EQ(t[0].passes, 2u);
    EXPECT_EQ(t[0].spp, 4u);
    EXPECT_EQ(t[2].passes, 1u);
    EXPECT_EQ(t[2].rect.x1, 40);
    // Without buffers or a tile estimate there is no error to show.
    EXPECT_EQ(t[0].relMse, -1.0);
}

TEST(JobView, TheContractIsTheUnitsTileAndSamples) {
    Job j = makeJob();
    const TileContract c = j.contract(j.units.index({5, 3}));
    EXPECT_EQ(c.tile.x0, 32);
    EXPECT_EQ(c.tile.y0, 16);
    EXPECT_EQ(c.sampleBegin, 6u);
    EXPECT_EQ(c.sampleEnd, 8u);
    EXPECT_EQ(c.imageWidth, 40);
    EXPECT_FALSE(c.region.has_value());  // no filter facts and no merge yet
}

TEST(JobView, AWorkUnitCarriesTheUnitsTileSamplesAndTheScene) {
    Job j = makeJob();
    j.rec.spec.mutable_manifest()->mutable_scene()->set_path("box.xml");
    j.rec.spec.set_integrator("<integrator type=\"path_mis\"/>");
    v1::WorkUnit wu;
    j.describeUnit(j.units.index({4, 2}), &wu);
    EXPECT_EQ(wu.job_id(), "job-t-1");
    EXPECT_EQ(wu.unit(), 16u);
    EXPECT_EQ(wu.tile_index(), 4u);
    EXPECT_EQ(wu.pass(), 2u);
    EXPECT_EQ(wu.tile().x0(), 16);
    EXPECT_EQ(wu.tile().y0(), 16);
    EXPECT_EQ(wu.tile().x1(), 32);
    EXPECT_EQ(wu.tile().y1(), 24);
    EXPECT_EQ(wu.sample_begin(), 4u);
    EXPECT_EQ(wu.sample_end(), 6u);
    EXPECT_EQ(wu.seed(), 7u);
    EXPECT_EQ(wu.manifest().scene().path(), "box.xml");
    EXPECT_EQ(wu.integrator(), j.rec.spec.integrator());
    EXPECT_EQ(wu.width(), 40);
}

TEST(JobView, APartialHeaderSaysWhatIsMergedSoFar) {
    Job j = makeJob();
    mergeNext(j, 12);
    const ExrAttributes partial = j.metadata(/*partial=*/true);
    EXPECT_EQ(std::get<int>(partial.at("samplesPerPixel")), 4);
    EXPECT_EQ(std::get<int>(partial.at("tessera.unitsDone")), 12);
    EXPECT_EQ(partial.count("tessera.partial"), 1u);
    const ExrAttributes final = j.metadata(/*partial=*/false);
    EXPECT_EQ(std::get<int>(final.at("samplesPerPixel")), 8);
    EXPECT_EQ(final.count("tessera.partial"), 0u);
    // A target-error job's tiles differ in samples: its count per pixel is the mean they got
    // (none yet), the cap is said apart.
    Job a = makeJob(1e-3);
    EXPECT_EQ(std::get<int>(a.metadata(false).at("samplesPerPixel")), 0);
    EXPECT_EQ(std::get<int>(a.metadata(false).at("tessera.maxSpp")), int(a.rec.spec.spp()));
    EXPECT_EQ(a.metadata(false).count("tessera.targetError"), 1u);
}

}  // namespace
}  // namespace tessera::coord
