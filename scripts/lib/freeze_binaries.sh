# Sourced by the long experiment scripts: `freeze_binaries DIR` copies the build's stal3d binary
# and its libraries into DIR/bin with the git revision they were built from (DIR/bin/REVISION), so
# that rebuilding the tree while an experiment of hours runs changes nothing in it. Run the copy
# with DIR/bin first on LD_LIBRARY_PATH (it comes before the build tree's RUNPATH).
freeze_binaries() {
  local dir=$1 build="${STAL3D_BUILD_DIR:-build}"
  mkdir -p "$dir/bin.tmp"
  cp "$build/stal3d/stal3d" "$build"/lib/libstal3d_*.so.* "$build"/ops/libstal3d_ops.so.* "$dir/bin.tmp/"
  { git rev-parse HEAD 2>/dev/null || echo unknown; git status --porcelain 2>/dev/null | grep -q . && echo "(with uncommitted changes)"; } \
    > "$dir/bin.tmp/REVISION" || true
  rm -rf "$dir/bin"
  mv "$dir/bin.tmp" "$dir/bin"
  echo "== froze the binaries of $(head -n 1 "$dir/bin/REVISION") into $dir/bin"
}
