#!/usr/bin/env bash
# Fuzzes every reader of outside data (issue 21): libFuzzer under AddressSanitizer +
# UndefinedBehaviorSanitizer, one binary (build-fuzz/, clang) with the reader chosen per run.
# Seeds: the real files in ../shared/data/real, the shipped configs, and what stal3d writes
# itself (a round file, a checkpoint). Writes results/reliability_fuzz.{md,json} (executions,
# coverage, findings per target); findings (crashing / leaking / hanging inputs) land in
# output/fuzz/findings/<target>/ and each becomes a regression test in tests/data/test_bad_inputs.cpp.
#
#   scripts/fuzz.sh [seconds per target, default 60] [target ...]   (targets: STAL3D_FUZZ_TARGET=list)
set -euo pipefail
cd "$(dirname "$0")/.."

seconds="${1:-60}"
shift || true
STAL3D_EXTRA_PACKAGES="clang libclang-rt-14-dev libomp-14-dev" scripts/setup.sh --no-build
build="${STAL3D_FUZZ_BUILD_DIR:-build-fuzz}"
export CCACHE_SLOPPINESS="pch_defines,time_macros,include_file_mtime,include_file_ctime"
if [[ ! -f $build/build.ninja ]]; then
  cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_COMPILER=clang++ \
    -DSTAL3D_FUZZ=ON -DSTAL3D_SANITIZE=address,undefined -DSTAL3D_BUILD_TESTS=OFF -DSTAL3D_BUILD_BENCH=OFF
fi
cmake --build "$build" --target stal3d_fuzz_readers -j "${STAL3D_JOBS:-$(nproc)}"
fuzzer="$build/tests/fuzz/stal3d_fuzz_readers"
# The revision the fuzzer was built from (commits made while it runs do not change it).
revision="$(git rev-parse --short HEAD 2>/dev/null || echo unknown)$(git status --porcelain 2>/dev/null | grep -q . && echo ' with uncommitted changes')"

out=output/fuzz
real=../shared/data/real
rm -rf "$out/seeds"
mkdir -p "$out/seeds" "$out/corpus" "$out/findings" "$out/logs"
seed() {  # target files...
  local t=$1; shift
  mkdir -p "$out/seeds/$t"
  for f in "$@"; do [[ -f $f ]] && cp "$f" "$out/seeds/$t/$(basename "$(dirname "$f")")_$(basename "$f")"; done
  return 0
}
seed kitti_label "$real"/kitti_object/training/label_2/*.txt "$real"/kitti_eval_sample/gt/*.txt
seed kitti_calib "$real"/kitti_object/training/calib/*.txt
seed kitti_results "$real"/kitti_eval_sample/det/*.txt
seed frame_ids "$real"/kitti_eval_sample/frame_ids.txt
seed lidar_labels "$real"/nuscenes_mini_demo/labels_lidar.txt "$real"/sustechpoints_example/derived/label_lidar/*.txt \
  "$real"/argoverse2_sensor/*/derived/label_ego/*.txt
seed json_configs configs/models/*.json configs/datasets/*.json configs/domains/*.json configs/experiments/*.json
mkdir -p "$out/seeds/points_bin" "$out/seeds/points_npy" "$out/seeds/custom_labels"
for f in "$real"/kitti_object/training/velodyne/*.bin; do
  [[ -f $f ]] && head -c 4096 "$f" > "$out/seeds/points_bin/$(basename "$f")"
done
mkdir -p "$out/seeds/lidar_points_ring"
for f in "$real"/nuscenes_mini_demo/samples/LIDAR_TOP/*.bin "$real"/sustechpoints_example/derived/velodyne/*.bin; do
  [[ -f $f ]] && head -c 4000 "$f" > "$out/seeds/lidar_points_ring/$(basename "$f")"  # 200 points of 5 floats
done
# A 2 x 4 float32 .npy (NumPy format 1.0: magic, header length, a dict padded to 64 bytes).
{
  header="{'descr': '<f4', 'fortran_order': False, 'shape': (2, 4), }"
  printf '\x93NUMPY\x01\x00\x76\x00%s' "$header"
  printf '%*s\n' $((118 - ${#header} - 1)) ''
  head -c 32 /dev/zero
} > "$out/seeds/points_npy/two_points.npy"
printf '1.5 2 -0.8 4.2 1.8 1.6 0.3 Car\n10 -3 -1 0.8 0.6 1.7 1.2 Pedestrian\n' > "$out/seeds/custom_labels/labels.txt"
STAL3D_FUZZ_WRITE_SEEDS="$out/seeds" "$fuzzer"

targets=("$@")
if ((${#targets[@]} == 0)); then
  targets=(kitti_label kitti_calib points_bin points_npy custom_labels frame_ids kitti_results round_file json_configs checkpoint
           lidar_labels lidar_points_ring beam_stats)
fi
# LibTorch's one-time registries outlive the process on purpose: only leaks of our code count.
export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:allocator_may_return_null=1}"
export LSAN_OPTIONS="suppressions=$PWD/tests/sanitizers/lsan.supp:print_suppressions=0"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
export OMP_NUM_THREADS=1
json="["
md="| target | seconds | executions | exec/s | coverage (edges) | features | corpus | peak RSS (MB) | findings |\n|---|---|---|---|---|---|---|---|---|\n"
for t in "${targets[@]}"; do
  mkdir -p "$out/corpus/$t" "$out/findings/$t"
  # Findings of earlier runs stay (each one is a regression test by now); count this run's only.
  touch "$out/logs/$t.start"
  echo "== $t (${seconds} s)"
  set +e
  STAL3D_FUZZ_TARGET="$t" "$fuzzer" "$out/corpus/$t" "$out/seeds/$t" -max_total_time="$seconds" -timeout=10 \
    -rss_limit_mb=2048 -malloc_limit_mb=256 -max_len=65536 -print_final_stats=1 -artifact_prefix="$out/findings/$t/" \
    > "$out/logs/$t.log" 2>&1
  rc=$?
  set -e
  execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$out/logs/$t.log" | grep -o '[0-9]*$' | tail -n 1)
  rate=$(grep -o 'stat::average_exec_per_sec: *[0-9]*' "$out/logs/$t.log" | grep -o '[0-9]*$' | tail -n 1)
  cov=$(grep -o 'cov: [0-9]*' "$out/logs/$t.log" | tail -n 1 | grep -o '[0-9]*')
  ft=$(grep -o 'ft: [0-9]*' "$out/logs/$t.log" | tail -n 1 | grep -o '[0-9]*')
  rss=$(grep -o 'stat::peak_rss_mb: *[0-9]*' "$out/logs/$t.log" | grep -o '[0-9]*$' | tail -n 1)
  corpus=$(find "$out/corpus/$t" -type f | wc -l)
  findings=$(find "$out/findings/$t" -type f -newer "$out/logs/$t.start" | wc -l)
  echo "   rc $rc, ${execs:-0} executions, cov ${cov:-0}, ${findings} findings (log $out/logs/$t.log)"
  md+="| $t | $seconds | ${execs:-0} | ${rate:-0} | ${cov:-0} | ${ft:-0} | $corpus | ${rss:-0} | $findings |\n"
  json+="{\"target\": \"$t\", \"seconds\": $seconds, \"executions\": ${execs:-0}, \"exec_per_s\": ${rate:-0},"
  json+=" \"coverage_edges\": ${cov:-0}, \"features\": ${ft:-0}, \"corpus\": $corpus, \"peak_rss_mb\": ${rss:-0},"
  json+=" \"findings\": $findings, \"exit_code\": $rc},"
done
json="${json%,}]"
mkdir -p results
{
  echo "# Fuzzing the readers (scripts/fuzz.sh $seconds)"
  echo
  echo "libFuzzer + ASan + UBSan (clang $(clang++ --version | head -n 1 | grep -o '[0-9][0-9.]*' | head -n 1)), $(date -u +%Y-%m-%d), revision $revision; a finding is a crash, a sanitizer report, a leak, a hang over 10 s, one allocation over 256 MB or more than 2 GB resident."
  echo
  printf "%b" "$md"
} > results/reliability_fuzz.md.tmp
mv results/reliability_fuzz.md.tmp results/reliability_fuzz.md
echo "$json" > results/reliability_fuzz.json.tmp
mv results/reliability_fuzz.json.tmp results/reliability_fuzz.json
cat results/reliability_fuzz.md
