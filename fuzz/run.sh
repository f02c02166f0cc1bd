#!/usr/bin/env bash
# Builds the libFuzzer targets (clang-14, ASan + UBSan + coverage) and runs each for SECONDS
# (default 60), one after the other, niced, with a corpus seeded from the project's scenes and
# meshes, tile EXRs and JobSpecs made by fuzz_seeds, and the reproducers of fuzz/regressions/.
#
#   fuzz/run.sh [SECONDS] [TARGET...]     TARGET: scene obj tile_exr jobspec complete (default: all)
#   fuzz/run.sh --replay BIN [TARGET...]  no fuzzing and no build of its own: the seeds and
#                                         regressions through BIN/fuzz_TARGET_replay, the
#                                         ordinary build's replay twins (the ctest fuzz.replay)
#
# Environment: TESSERA_FUZZ_BUILD (build dir, default build-fuzz/), TESSERA_FUZZ_WORK (corpora,
# crashes and logs; default BUILD/fuzz-work), TESSERA_FUZZ_JOBS (build parallelism, 2).
# Exit code 1 if any target found a crash (the input is in WORK/artifacts/) or did not build.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
REPLAY_BIN=""
if [ "${1:-}" = --replay ]; then
  REPLAY_BIN="$(cd "${2:?fuzz: --replay needs the folder of the replay programs}" && pwd)"
  shift 2
else
  SECONDS_PER_TARGET="${1:-60}"
  shift || true
fi
TARGETS=("$@")
[ ${#TARGETS[@]} -gt 0 ] || TARGETS=(scene obj tile_exr jobspec complete)
BUILD="${TESSERA_FUZZ_BUILD:-$ROOT/build-fuzz}"
WORK="${TESSERA_FUZZ_WORK:-$BUILD/fuzz-work}"
JOBS="${TESSERA_FUZZ_JOBS:-2}"

SEEDER="$BUILD/bin/fuzz_seeds"
if [ -n "$REPLAY_BIN" ]; then
  SEEDER="$REPLAY_BIN/fuzz_seeds"
else
  CC_BIN="$(command -v clang-14 || true)"
  CXX_BIN="$(command -v clang++-14 || true)"
  if [ -z "$CC_BIN" ] || [ -z "$CXX_BIN" ]; then
    echo "fuzz: clang-14 is not installed (scripts/setup.sh --mode fuzz installs clang-14 and libclang-rt-14-dev)" >&2
    exit 1
  fi

  # A separate build tree: the instrumentation applies to every library under test.
  if [ ! -f "$BUILD/CMakeCache.txt" ]; then
    CC="$CC_BIN" CXX="$CXX_BIN" cmake -G Ninja -S "$ROOT" -B "$BUILD" \
      -DCMAKE_BUILD_TYPE=RelWithDebInfo "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1 -gline-tables-only" \
      "-DCMAKE_C_FLAGS_RELWITHDEBINFO=-O1 -gline-tables-only" -DTESSERA_BUILD_TESTS=OFF -DTESSERA_FUZZ=ON \
      "-DTESSERA_SANITIZE=fuzzer-no-link;address;undefined" >/dev/null
  fi
  EXES=()
  for t in "${TARGETS[@]}"; do EXES+=("fuzz_$t"); done
  nice -n 10 cmake --build "$BUILD" -j "$JOBS" --target "${EXES[@]}" fuzz_seeds
fi

# Seeds, rebuilt every run from what is in the tree; the corpora under WORK keep growing.
SEEDS="$WORK/seeds"
BASE="$WORK/base"   # the folder fuzz_scene resolves mesh file names against
rm -rf "$SEEDS" "$BASE"
mkdir -p "$SEEDS"/{scene,obj} "$BASE" "$WORK/artifacts"
"$SEEDER" "$SEEDS" >/dev/null
n=0
while IFS= read -r -d '' xml; do
  n=$((n + 1))
  cp "$xml" "$SEEDS/scene/$n-$(basename "$xml")"
  dir="$(dirname "$xml")"
  # The meshes the scene names, at the same relative paths, so mutants still find them.
  (cd "$dir" && find . -type f -name '*.obj' -size -256k -print0 | xargs -0 -r cp --parents -t "$BASE" 2>/dev/null) || true
done < <(find "$ROOT/scenes" "$ROOT/tests" -type f -name '*.xml' -size -64k -not -path '*/build*' -print0)
m=0
while IFS= read -r -d '' obj; do
  m=$((m + 1))
  cp "$obj" "$SEEDS/obj/$m-$(basename "$obj")"
done < <(find "$ROOT/scenes" "$ROOT/tests" -type f -name '*.obj' -size -64k -not -path '*/build*' -print0)
echo "fuzz: seeds: $n scenes, $m meshes, $(ls "$SEEDS/tile_exr" | wc -l) tiles, $(ls "$SEEDS/jobspec" | wc -l) job specs, $(ls "$SEEDS/complete" | wc -l) completions"

export TESSERA_FUZZ_BASEDIR="$BASE"
# UBSan findings must stop the run like ASan's do.
export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1"
export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=0}"
status=0
SUMMARY="$WORK/summary.txt"
: > "$SUMMARY"
if [ -n "$REPLAY_BIN" ]; then
  for t in "${TARGETS[@]}"; do
    dirs=("$SEEDS/$t")
    [ -d "$ROOT/fuzz/regressions/$t" ] && dirs+=("$ROOT/fuzz/regressions/$t")
    line="$t: $("$REPLAY_BIN/fuzz_${t}_replay" "${dirs[@]}" 2>&1 | tail -3 | tr '\n' ' ')" || status=1
    echo "fuzz: $line" | tee -a "$SUMMARY"
  done
  exit $status
fi
for t in "${TARGETS[@]}"; do
  exe="$BUILD/bin/fuzz_$t"
  corpus="$WORK/corpus/$t"
  mkdir -p "$corpus"
  dict=()
  [ -f "$ROOT/fuzz/$t.dict" ] && dict=("-dict=$ROOT/fuzz/$t.dict")
  dirs=("$corpus" "$SEEDS/$t")
  [ -d "$ROOT/fuzz/regressions/$t" ] && dirs+=("$ROOT/fuzz/regressions/$t")
  log="$WORK/$t.log"
  echo "fuzz: $t for ${SECONDS_PER_TARGET}s (log $log)"
  rc=0
  nice -n 19 "$exe" -max_total_time="$SECONDS_PER_TARGET" -timeout=10 -rss_limit_mb=2048 \
    -max_len=65536 -print_final_stats=1 -artifact_prefix="$WORK/artifacts/$t-" "${dict[@]}" \
    "${dirs[@]}" >"$log" 2>&1 || rc=$?
  execs="$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' || echo '?')"
  speed="$(grep -o 'stat::average_exec_per_sec: *[0-9]*' "$log" | grep -o '[0-9]*$' || echo '?')"
  last="$(grep -E '^#[0-9]+' "$log" | tail -1 | grep -o 'cov: [0-9]* ft: [0-9]* corp: [0-9]*/[0-9a-zA-Z]*' || true)"
  line="$t: exit $rc, $execs execs, $speed/s, $last, corpus $(ls "$corpus" | wc -l) files"
  echo "fuzz: $line" | tee -a "$SUMMARY"
  if [ "$rc" -ne 0 ]; then
    status=1
    grep -E 'ERROR:|SUMMARY:|runtime error|Test unit written' "$log" | head -8 >&2 || true
  fi
done
exit $status
