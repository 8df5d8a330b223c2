#!/usr/bin/env bash
# scripts/lib/freeze_binaries.sh's copy of the build, run by hand: with LD_LIBRARY_PATH unset, the
# copied CLI and its copied libraries load each other from the copy, not from the build tree, and the
# copy runs (--version, and eval on the real KITTI sample when the shared data has it).
# Usage: frozen_binaries_script.sh SOURCE_DIR BUILD_DIR WORK_DIR [SHARED_DATA]
set -euo pipefail
src=$1 build=$2 work=$3 shared=${4:-}
fail() { echo "FAIL: $*" >&2; exit 1; }
rm -rf "$work"
source "$src/scripts/lib/freeze_binaries.sh"
copy_build_binaries "$build" "$work/bin"
copy=$(cd "$work/bin" && pwd -P)
unset LD_LIBRARY_PATH

# Every library of ours that the loader resolves, for the CLI and for each copied library.
n=0
for f in "$copy"/stal3d "$copy"/libstal3d_*.so.*; do
  [[ -L $f ]] && continue
  while read -r name _ path _; do
    [[ $name == libstal3d_* ]] || continue
    [[ $path == "$copy"/* ]] || fail "$(basename "$f") loads $name from '$path', not from the copy $copy"
    n=$((n + 1))
  done < <(ldd "$f")
done
((n >= 10)) || fail "only $n of our libraries seen in ldd's output: is the copy complete?"

cmake -DCLI="$copy/stal3d" -DWHAT=frozen -DSHARED_DATA="$shared" -P "$src/tests/cmake/run_check_installed_cli.cmake" ||
  fail "the copied stal3d did not run"
echo "frozen binaries: $n library loads from the copy"
rm -rf "$work"
