#!/usr/bin/env bash
# `stal3d compare --curves` on the hand-made runs of tests/cli_fixtures/compare: the JSON holds each
# run's AP at every evaluation record that has the class (Stage I's and II's alike, other records
# and classes left out), the PNG is written at the plot's size, the table says where it is; a run
# without metrics.jsonl and a bad metric are refused by name.
# Usage: compare_curves_script.sh CLI WORK_DIR
set -euo pipefail
cli=$1 work=$2
fixtures="$(cd "$(dirname "$0")/.." && pwd)/cli_fixtures/compare"
fail() { echo "FAIL: $*" >&2; exit 1; }
rm -rf "$work"
mkdir -p "$work"
"$cli" compare --run "source=$fixtures/source" --run "model=$fixtures/model" --curves "$work/plots/curves.png" \
  --curve-class Car --out "$work/table" > "$work/log" 2>&1 || { cat "$work/log"; fail "compare --curves"; }
grep -q "^Curves: $work/plots/curves.png (Car AP_3D at each evaluation against the optimizer step).$" "$work/table.md" ||
  fail "the table's curve line: $(cat "$work/table.md")"
python3 - "$work/table.json" "$work/plots/curves.png" <<'PY' || fail "curves"
import json, struct, sys
t = json.load(open(sys.argv[1]))
assert t["curves"] == {"source": [[10, 4.0], [20, 10.0]], "model": [[10, 12.5], [20, 15.0]]}, t["curves"]
assert t["curves_of"] == {"class": "Car", "metric": "3d", "png": sys.argv[2]}, t["curves_of"]
png = open(sys.argv[2], "rb").read()
assert png[:8] == b"\x89PNG\r\n\x1a\n" and png[12:16] == b"IHDR", "not a PNG"
assert struct.unpack(">II", png[16:24]) == (960, 540), struct.unpack(">II", png[16:24])
PY
"$cli" compare --run "source=$fixtures/source" --run "model=$fixtures/model" --curves "$work/bev.png" \
  --curve-class Car --curve-metric bev --out "$work/bev" > /dev/null 2>&1 || fail "compare --curve-metric bev"
python3 -c 'import json, sys; c = json.load(open(sys.argv[1]))["curves"]; assert c["model"] == [[10, 38.0], [20, 40.0]], c' \
  "$work/bev.json" || fail "the BEV curve"
out=$("$cli" compare --run "source=$fixtures/source" --run "oracle=$fixtures/oracle" --curves "$work/x.png" --curve-class Car 2>&1) &&
  fail "a run without metrics.jsonl drew a curve"
grep -q -- "--curves: run oracle: .*metrics.jsonl missing" <<< "$out" || fail "no metrics: $out"
out=$("$cli" compare --run "source=$fixtures/source" --curves "$work/x.png" --curve-class Truck 2>&1) &&
  fail "a class without evaluations drew a curve"
grep -q -- "has no evaluation with ap/Truck_3d_moderate_r40" <<< "$out" || fail "no evaluations: $out"
out=$("$cli" compare --run "source=$fixtures/source" --curves "$work/x.png" --curve-metric 2d 2>&1) && fail "metric 2d accepted"
grep -q -- "--curve-metric: expected bev or 3d, got 2d" <<< "$out" || fail "bad metric: $out"
echo "compare curves: ok"
