// Runs the `tessera` program (TESSERA_BIN) as a user would, for the tests of its commands.
#pragma once

#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <string>

#include "tessera/file.h"
#include "test_util.h"

namespace tessera::testing {

struct TesseraRun {
    int status = -1;
    std::string out, err;
};

// `args` are shell words (quote paths); `env` is put before the command (e.g. "PATH=/x").
inline TesseraRun runTesseraIn(const std::string& args, const ScratchDir& dir,
                               const std::string& env = "") {
    std::string errFile = dir.file("stderr.txt");
    std::string cmd = (env.empty() ? "" : "env " + env + " ") + "\"" + TESSERA_BIN + "\" " + args +
                      " 2>\"" + errFile + "\"";
    TesseraRun r;
    FILE* p = popen(cmd.c_str(), "r");
    if (!p) return r;
    std::array<char, 4096> buf;
    size_t n;
    while ((n = fread(buf.data(), 1, buf.size(), p)) > 0) r.out.append(buf.data(), n);
    int st = pclose(p);
    r.status = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
    r.err = readWholeFile(errFile).value_or("");
    return r;
}

inline std::string quoted(const std::string& s) { return "\"" + s + "\""; }

}  // namespace tessera::testing
