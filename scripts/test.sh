#!/usr/bin/env bash
# The whole test suite: set-up (dependencies + build), then every ctest label.
# Pass ctest arguments to run a part, e.g. `scripts/test.sh -L unit`.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
cd build
ctest --output-on-failure --timeout 1200 -j "$(nproc)" "$@"
