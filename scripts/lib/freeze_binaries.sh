# Sourced by the long experiment scripts. `use_frozen_binaries DIR [REFREEZE]` sets up the machine
# (scripts/setup.sh), and on the first start (or with REFREEZE 1) copies the build's stal3d binary
# and its libraries into DIR/bin with the git revision they were built from (DIR/bin/REVISION), so
# that rebuilding the tree while an experiment of hours runs changes nothing in it. It sets `bin`
# to the copy and puts DIR/bin first on LD_LIBRARY_PATH. The copy runs by hand without it too:
# the build gives the CLI and the libraries a RUNPATH that starts with $ORIGIN (cmake/Stal3dInstall.cmake),
# so each loads the libraries beside it before the build tree's (which a rebuild may have changed).

# copy_build_binaries BUILD DEST: the CLI and every library of ours it loads, into DEST (made if missing).
copy_build_binaries() {
  mkdir -p "$2"
  cp "$1/stal3d/stal3d" "$1"/lib/libstal3d_*.so.* "$1"/ops/libstal3d_ops.so.* "$2/"
}

use_frozen_binaries() {
  local dir=$1 refreeze=${2:-0} build="${STAL3D_BUILD_DIR:-build}"
  if [[ ! -x $dir/bin/stal3d || $refreeze == 1 ]]; then
    scripts/setup.sh
    copy_build_binaries "$build" "$dir/bin.tmp"
    { git rev-parse HEAD 2>/dev/null || echo unknown; git status --porcelain 2>/dev/null | grep -q . && echo "(with uncommitted changes)"; } \
      > "$dir/bin.tmp/REVISION" || true
    rm -rf "$dir/bin"
    mv "$dir/bin.tmp" "$dir/bin"
    echo "== froze the binaries of $(head -n 1 "$dir/bin/REVISION") into $dir/bin"
  else
    scripts/setup.sh --no-build
  fi
  bin="$dir/bin/stal3d"
  export LD_LIBRARY_PATH="$dir/bin${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
}
