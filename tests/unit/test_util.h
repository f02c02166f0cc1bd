// Shared helpers of the unit tests: scratch folders, "this must fail here" checks and the bits
// of a float (for results that must agree bit for bit).
#pragma once

#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <bit>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <functional>
#include <random>
#include <string>

#include "tessera/render/core/error.h"

namespace tessera::testing {

inline uint32_t bitsOf(float f) { return std::bit_cast<uint32_t>(f); }

// A fresh folder under the system temp dir, removed at the end of the test.
class ScratchDir {
public:
    ScratchDir() {
        static std::atomic<int> counter{0};
        auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
        std::string name = std::string("tessera-unit-") + std::to_string(::getpid()) + "-" +
                           std::to_string(counter++) + "-" + (info ? info->name() : "x");
        path_ = std::filesystem::temp_directory_path() / name;
        std::filesystem::remove_all(path_);
        std::filesystem::create_directories(path_);
    }
    ~ScratchDir() {
        std::error_code ec;
        std::filesystem::remove_all(path_, ec);
    }
    std::string path() const { return path_.string(); }
    std::string file(const std::string& name) const { return (path_ / name).string(); }
    std::string write(const std::string& name, const std::string& text) const {
        std::string p = file(name);
        std::ofstream(p, std::ios::binary) << text;
        return p;
    }

private:
    std::filesystem::path path_;
};

struct ExpectedError {
    int line = 0;
    std::string substring;
};

// Runs `f`, which must throw a SceneError at `line` whose message contains `substring`.
inline ::testing::AssertionResult throwsSceneErrorAt(const std::function<void()>& f, int line,
                                                     const std::string& substring,
                                                     const std::string& file = "") {
    try {
        f();
    } catch (const SceneError& e) {
        std::string what = e.what();
        if (e.where().line != line)
            return ::testing::AssertionFailure()
                   << "error at line " << e.where().line << " instead of " << line << ": " << what;
        if (what.find(substring) == std::string::npos)
            return ::testing::AssertionFailure()
                   << "message lacks \"" << substring << "\": " << what;
        if (!file.empty() && e.where().file != file)
            return ::testing::AssertionFailure() << "error names file \"" << e.where().file
                                                 << "\" instead of \"" << file << "\": " << what;
        return ::testing::AssertionSuccess();
    } catch (const std::exception& e) {
        return ::testing::AssertionFailure() << "threw a non-scene error: " << e.what();
    }
    return ::testing::AssertionFailure() << "did not throw";
}

}  // namespace tessera::testing
