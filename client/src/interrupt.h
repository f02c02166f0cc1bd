// What Ctrl-C does in the client. By default it ends the process silently with 130; a
// command that has something to say or to save first sets one of these up.
#pragma once

#include <atomic>
#include <string>

namespace tessera::cli {

// From now on SIGINT prints "tessera: interrupted: MESSAGE" and exits 130 at once (for
// commands that only wait, e.g. on a farm job that goes on without them).
void onInterrupt(const std::string& message);

// From now on the first SIGINT prints "tessera: interrupted: MESSAGE" and sets the flag,
// for the command to finish what it can (a render writes what its finished passes hold);
// a second SIGINT exits 130 at once.
const std::atomic<bool>& interruptFlag(const std::string& message);

}  // namespace tessera::cli
