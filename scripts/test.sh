#!/usr/bin/env bash
# The whole test suite: set-up (every package, podman's networking, every target), then
# every ctest label.
# Pass ctest arguments to run a part, e.g. `scripts/test.sh -L unit`.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh --mode test
cd build
ctest --output-on-failure --timeout 1200 -j "$(nproc)" "$@"
