#!/usr/bin/env bash
# Set-up + build, then the test suite. Usage: scripts/test.sh [--sanitize LIST] [--all] [ctest args...]
#   The default run skips tests labelled `long` (kept under 15 minutes on 2 cores with the build);
#   `--all` runs them too. `slow` marks tests of 10 s or more that still run by default.
#   After the suite, the default run builds the readers' suite (stal3d_reader_tests: the two bottom
#   layers, the readers of outside data) under AddressSanitizer + UndefinedBehaviorSanitizer into
#   build-sanitize-readers/ and runs it (a few minutes; CI's sanitizer pass; STAL3D_SANITIZED_READERS=0
#   leaves it out).
#   `--sanitize address,undefined` (or `thread`) builds everything with those sanitizers into
#   build-sanitize-<list>/ and runs all suites there (RelWithDebInfo; about an hour on 2 cores,
#   not part of CI).
set -euo pipefail
cd "$(dirname "$0")/.."
# LibTorch's registries live until exit on purpose; undefined behaviour stops the test.
sanitizer_env() {
  export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1}"
  export LSAN_OPTIONS="${LSAN_OPTIONS:-suppressions=$PWD/tests/sanitizers/lsan.supp:print_suppressions=0}"
  export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"
  export TSAN_OPTIONS="${TSAN_OPTIONS:-halt_on_error=1:suppressions=$PWD/tests/sanitizers/tsan.supp}"
}
full_sanitize=0
if [ "${1:-}" = "--sanitize" ]; then
  sanitize="${2:?--sanitize needs a list: address,undefined or thread}"
  shift 2
  export STAL3D_BUILD_DIR="${STAL3D_BUILD_DIR:-build-sanitize-${sanitize//,/-}}"
  export STAL3D_CMAKE_ARGS="-DSTAL3D_SANITIZE=$sanitize -DCMAKE_BUILD_TYPE=RelWithDebInfo -DSTAL3D_BUILD_BENCH=OFF"
  sanitizer_env
  full_sanitize=1
fi
# Headless Chromium renders the 3-D HTML viewer in its test (tests/viz/test_html_scene.cpp).
STAL3D_EXTRA_PACKAGES="chromium" scripts/setup.sh
build_dir="${STAL3D_BUILD_DIR:-build}"
args=(--output-on-failure)
if [ "${1:-}" = "--all" ]; then
  shift
else
  args+=(-LE long)
fi
(cd "$build_dir" && STAL3D_NUM_THREADS="${STAL3D_NUM_THREADS:-1}" ctest "${args[@]}" "$@")

# The readers of outside data once more under ASan + UBSan: only their two layers are instrumented
# (stal3d_core, stal3d_data_files), LibTorch and the rest are not built there.
if [[ $full_sanitize == 0 && ${STAL3D_SANITIZED_READERS:-1} != 0 ]]; then
  readers_dir=build-sanitize-readers
  export CCACHE_SLOPPINESS="pch_defines,time_macros,include_file_mtime,include_file_ctime"
  if [ ! -f "$readers_dir/build.ninja" ]; then
    mkdir -p "$readers_dir"
    cmake -S . -B "$readers_dir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DSTAL3D_SANITIZE=address,undefined \
      -DSTAL3D_BUILD_BENCH=OFF > "$readers_dir/configure.log" 2>&1 || { cat "$readers_dir/configure.log"; exit 1; }
  fi
  echo "== the readers' suite under AddressSanitizer + UndefinedBehaviorSanitizer ($readers_dir)"
  cmake --build "$readers_dir" --target stal3d_reader_tests -j "${STAL3D_JOBS:-$(nproc)}"
  sanitizer_env
  STAL3D_NUM_THREADS=1 "$readers_dir/tests/stal3d_reader_tests" --gtest_brief=1
fi
