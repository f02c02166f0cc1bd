// A unit's log on the worker: the lines the render path adds, what the thread logs through
// spdlog at warn or above while the unit is bound to it, and its bound.
#include "unit_log.h"

#include <gtest/gtest.h>
#include <spdlog/spdlog.h>

#include <thread>

#include "tessera/farm/utf8.h"

namespace tessera::workersvc {
namespace {

TEST(UnitLog, KeepsTheLinesItIsGivenWithTheirLevel) {
    UnitLog log;
    log.info("rendered 32x32 pixels");
    log.warn("{} invalid samples (NaN, infinite or negative radiance) dropped", 7);
    log.error("the unit failed: {}", "boom");
    const std::string t = log.text();
    EXPECT_NE(t.find("rendered 32x32 pixels\n"), std::string::npos) << t;
    EXPECT_NE(t.find("warn  7 invalid samples"), std::string::npos) << t;
    EXPECT_NE(t.find("error the unit failed: boom"), std::string::npos) << t;
    EXPECT_EQ(log.droppedLines(), 0u);
}

TEST(UnitLog, TakesTheWarningsItsThreadLogsWhileBound) {
    installUnitLogSink();
    installUnitLogSink();  // once only: a line is not taken twice
    UnitLog log;
    spdlog::warn("before the unit is bound");
    {
        UnitLogScope scope(log);
        spdlog::info("an info line stays in the worker's log only");
        spdlog::warn("scene: the texture {} is missing", "wood.png");
        spdlog::error("an error while rendering");
        // Another thread's warnings are its own units' business.
        std::thread([] { spdlog::warn("another thread's warning"); }).join();
    }
    spdlog::warn("after the unit");
    const std::string t = log.text();
    EXPECT_NE(t.find("warn  scene: the texture wood.png is missing\n"), std::string::npos) << t;
    EXPECT_NE(t.find("error an error while rendering\n"), std::string::npos) << t;
    EXPECT_EQ(t.find("before"), std::string::npos) << t;
    EXPECT_EQ(t.find("after"), std::string::npos) << t;
    EXPECT_EQ(t.find("info line"), std::string::npos) << t;
    EXPECT_EQ(t.find("another thread"), std::string::npos) << t;
    EXPECT_EQ(t.find("is missing"), t.rfind("is missing")) << t;
    EXPECT_EQ(UnitLog::current(), nullptr);
}

TEST(UnitLog, ScopesNest) {
    UnitLog outer, inner;
    UnitLogScope a(outer);
    {
        UnitLogScope b(inner);
        EXPECT_EQ(UnitLog::current(), &inner);
    }
    EXPECT_EQ(UnitLog::current(), &outer);
}

TEST(UnitLog, IsBoundedAndSaysWhatItLeftOut) {
    UnitLog log(1024);
    for (int i = 0; i < 1000; ++i) log.warn("line {} of a unit that warns a lot", i);
    const std::string t = log.text();
    EXPECT_LE(t.size(), 1024u);
    EXPECT_GT(log.droppedLines(), 900u);
    EXPECT_NE(t.find("line 0 of"), std::string::npos);
    EXPECT_NE(t.find(std::to_string(log.droppedLines()) + " more lines left out"),
              std::string::npos)
        << t;
}

TEST(UnitLog, CutsAnOversizedLineOnACharacterBoundaryAndRepairsBadBytes) {
    UnitLog log(256);
    std::string huge;
    for (int i = 0; i < 200; ++i) huge += "\xc3\xa9";  // é
    log.warn("{}", huge);
    log.warn("bad \xff\xfe bytes");
    const std::string t = log.text();
    EXPECT_LE(t.size(), 256u);
    EXPECT_TRUE(farm::isValidUtf8(t)) << t;
    EXPECT_NE(t.find("\xc3\xa9\xc3\xa9"), std::string::npos);

    UnitLog bad;
    bad.info("bad \xff\xfe bytes");
    EXPECT_TRUE(farm::isValidUtf8(bad.text()));
    EXPECT_NE(bad.text().find("bad \xef\xbf\xbd"), std::string::npos) << bad.text();
}

}  // namespace
}  // namespace tessera::workersvc
