// Every malformed scene and mesh of cases/ (listed with its expectation in cases.tsv, written
// by generate.py) must be refused with a one-line message at the stated FILE:LINE that
// contains the stated fragment: once through `tessera render` (exit code 2; a signal or a
// timeout is a failure) and once in this process through loadScene(). good.xml is the
// positive control: it must render, so a renderer that refuses everything fails here too.
//
// Usage: tessera_bad_scenes_test TESSERA_BIN CASES_TSV CASES_DIR WORK_DIR
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "tessera/error.h"
#include "tessera/file.h"
#include "tessera/render/scene/parser.h"
#include "tessera/render/scene/scene.h"

extern char** environ;

namespace fs = std::filesystem;

namespace {

struct Case {
    std::string scene, file, fragment;
    int line = 0;
};

struct RunResult {
    bool signaled = false, timedOut = false;
    int code = -1, signal = 0;
    std::string err;
};

std::string slurp(const fs::path& p) { return tessera::readWholeFile(p).value_or(""); }

// Runs argv with stdout/stderr to files; kills it after `timeoutSec` (a hang is a failure too).
RunResult run(const std::vector<std::string>& args, const fs::path& errFile, int timeoutSec) {
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
    posix_spawn_file_actions_addopen(&fa, 2, errFile.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    pid_t pid = 0;
    RunResult r;
    if (posix_spawn(&pid, argv[0], &fa, nullptr, argv.data(), environ) != 0) {
        posix_spawn_file_actions_destroy(&fa);
        r.err = "cannot start " + args[0];
        return r;
    }
    posix_spawn_file_actions_destroy(&fa);
    int status = 0;
    auto end = std::chrono::steady_clock::now() + std::chrono::seconds(timeoutSec);
    while (waitpid(pid, &status, WNOHANG) == 0) {
        if (std::chrono::steady_clock::now() > end) {
            kill(pid, SIGKILL);
            waitpid(pid, &status, 0);
            r.timedOut = true;
            break;
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    if (WIFSIGNALED(status)) {
        r.signaled = true;
        r.signal = WTERMSIG(status);
    } else if (WIFEXITED(status)) {
        r.code = WEXITSTATUS(status);
    }
    r.err = slurp(errFile);
    return r;
}

std::vector<Case> readCases(const std::string& tsv) {
    std::vector<Case> out;
    std::ifstream in(tsv);
    std::string line;
    while (std::getline(in, line)) {
        if (line.empty() || line[0] == '#') continue;
        std::vector<std::string> f;
        std::stringstream ss(line);
        for (std::string x; std::getline(ss, x, '\t');) f.push_back(x);
        if (f.size() == 3) f.push_back("");
        if (f.size() != 4) {
            std::cerr << "malformed line in " << tsv << ": " << line << "\n";
            std::exit(2);
        }
        out.push_back({f[0], f[1], f[3], std::stoi(f[2])});
    }
    return out;
}

}  // namespace

int main(int argc, char** argv) {
    if (argc != 5) {
        std::cerr << "usage: " << argv[0] << " TESSERA_BIN CASES_TSV CASES_DIR WORK_DIR\n";
        return 2;
    }
    const std::string bin = argv[1];
    const fs::path casesDir = argv[3], work = argv[4];
    fs::remove_all(work);
    fs::create_directories(work);
    std::vector<Case> cases = readCases(argv[2]);
    // The issue asks for at least 40; fewer means cases.tsv was truncated or not regenerated.
    if (cases.size() < 40) {
        std::cerr << "only " << cases.size() << " cases in " << argv[2] << "\n";
        return 1;
    }

    int failures = 0;
    auto fail = [&](const Case& c, const std::string& how, const std::string& what) {
        ++failures;
        std::cerr << "FAIL " << c.scene << " [" << how << "]: " << what << "\n";
    };
    auto renderArgs = [&](const fs::path& scene, const fs::path& out) {
        return std::vector<std::string>{bin,     "render", scene.string(), "-o", out.string(),
                                        "--spp", "1",      "--threads",    "1",  "--no-log"};
    };

    // Positive control, both ways.
    {
        fs::path out = work / "good.exr";
        RunResult r = run(renderArgs(casesDir / "good.xml", out), work / "good.err", 120);
        if (r.signaled || r.code != 0 || !fs::exists(out)) {
            std::cerr << "FAIL good.xml does not render (exit " << r.code << "): " << r.err;
            ++failures;
        }
        try {
            tessera::ParseOptions po;
            po.sampleCountOverride = 1;
            tessera::loadScene((casesDir / "good.xml").string(), po);
        } catch (const std::exception& e) {
            std::cerr << "FAIL good.xml does not load in-process: " << e.what() << "\n";
            ++failures;
        }
    }

    for (const Case& c : cases) {
        const fs::path scene = casesDir / c.scene;
        const std::string where = "/" + c.file + ":" + std::to_string(c.line) + ":";
        fs::path out = work / (c.scene + ".exr");
        RunResult r = run(renderArgs(scene, out), work / (c.scene + ".err"), 60);
        if (r.signaled)
            fail(c, "render",
                 "killed by signal " + std::to_string(r.signal) + "; stderr: " + r.err);
        else if (r.timedOut)
            fail(c, "render", "did not finish within 60 s");
        else if (r.code != 2)
            fail(c, "render",
                 "exit code " + std::to_string(r.code) + " (expected 2); stderr: " + r.err);
        else if (r.err.rfind("tessera: error: ", 0) != 0 || r.err.find('\n') != r.err.size() - 1)
            fail(c, "render", "not one \"tessera: error:\" line: " + r.err);
        else if (r.err.find(where) == std::string::npos)
            fail(c, "render", "no location " + where.substr(1) + " in: " + r.err);
        else if (r.err.find(c.fragment) == std::string::npos)
            fail(c, "render", "no \"" + c.fragment + "\" in: " + r.err);
        if (fs::exists(out)) fail(c, "render", "an image was written");

        try {
            tessera::ParseOptions po;
            po.sampleCountOverride = 1;
            tessera::loadScene(scene.string(), po);
            fail(c, "in-process", "loadScene accepted it");
        } catch (const tessera::SceneError& e) {
            std::string got =
                fs::path(e.where().file).filename().string() + ":" + std::to_string(e.where().line);
            if (got != c.file + ":" + std::to_string(c.line))
                fail(c, "in-process", "reported at " + got + ": " + e.what());
            else if (std::string(e.what()).find(c.fragment) == std::string::npos)
                fail(c, "in-process", std::string("no \"") + c.fragment + "\" in: " + e.what());
        } catch (const std::exception& e) {
            fail(c, "in-process", std::string("not a SceneError: ") + e.what());
        }
    }
    std::cout << cases.size() << " bad scenes, " << failures << " failures\n";
    return failures == 0 ? 0 : 1;
}
