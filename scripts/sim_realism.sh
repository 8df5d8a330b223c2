#!/usr/bin/env bash
# The simulator judged on real LiDAR (issue 24): writes results/sim_realism.md + .json.
#  1. Realism statistics (stal3d dataset-stats: points per object by distance, ground density by
#     range, background share, intensity histogram) of the real KITTI frames in
#     ../shared/data/real/kitti_object beside simulated kitti_like and kitti_like_urban frames.
#  2. A lite SECOND-IoU trained only on each simulated domain (the demo's oracle recipe: Stage I on
#     160 labelled frames), run on the real frames and scored there: KITTI AP (BEV / 3-D at the
#     strict and loose overlaps) and, since three frames give no stable AP, the Car ground truth it
#     finds and its false positives per frame at the operating score, within the lite model's 51.2 m.
#     Beside them the ceiling: the labels themselves scored as detections (a perfect detector; with
#     few labelled cars the devkit's sampled precision keeps even its AP far below 100).
#  3. BEV pictures of a real frame with each model's detections and of a simulated frame.
#  4. The sim -> real task (configs/experiments/tasks/waymo_to_real_kitti.json): STAL3D from the
#     model zoo's lite ROS weights (models/lite/source_ros.pt, simulated waymo_like) with the real
#     frames as the unlabelled target, scored on them like the models above. The real frames are
#     linked into data/real_kitti with an ImageSets split listing every frame for train and val
#     (three frames cannot be split; the config says what that means).
#  5. (also alone, with --sensors-only, in a minute) The other real sensors of ../shared/data/real
#     (nuScenes HDL-32E, SUSTechPOINTS 40-beam, Argoverse 2 two VLP-32C, one frame each) beside the
#     simulated presets of such sensors (nuscenes_like, nuscenes_like_urban, lyft_like,
#     sustech_like_urban), and the
#     real KITTI frames beam by beam (rings from the point order) beside kitti_like and
#     kitti_like_urban, with the beam-dropout fits, into results/sim_realism_sensors.md.
# Resumable: simulated frames and finished trainings are kept (output/realism, data/realism); a
# folder whose preset changed is simulated anew, and the model trained on it trained again.
#
#   scripts/sim_realism.sh              about 30 minutes on 2 cores
#   options: --frames N (400 per domain), --threads T (2), --score S (operating score, 0.5),
#            --adapt-epochs N (STAL3D epochs on the real frames, 2), --sensors-only (part 5 alone)
set -euo pipefail
cd "$(dirname "$0")/.."

frames=400
threads=2
score=0.5
adapt_epochs=2
sensors_only=0
while (($#)); do
  case "$1" in
    --frames) frames="$2"; shift ;;
    --threads) threads="$2"; shift ;;
    --score) score="$2"; shift ;;
    --adapt-epochs) adapt_epochs="$2"; shift ;;
    --sensors-only) sensors_only=1 ;;
    *) echo "usage: scripts/sim_realism.sh [--frames N] [--threads T] [--score S] [--adapt-epochs N] [--sensors-only]" >&2; exit 2 ;;
  esac
  shift
done
scripts/setup.sh --no-build >/dev/null
bin="${STAL3D_BIN:-${STAL3D_BUILD_DIR:-build}/stal3d/stal3d}"
[[ -x $bin ]] || scripts/setup.sh
real="${STAL3D_REAL_KITTI:-../shared/data/real/kitti_object}"
data=data/realism
out=output/realism
mkdir -p "$out" results
domains=(kitti_like kitti_like_urban)

# The simulated folders here are caches of this script: a folder whose preset changed is simulated
# anew and the model trained on its old frames trained again (simulate_for_run, simulate_cache).
source scripts/lib/sim_cache.sh

# Part 5: each real frame in its sensor's frame with +x forward (nuScenes' LIDAR_TOP frame has +y
# forward; Argoverse 2's points are in the ego frame, the upper LiDAR at x 1.35, z 1.64 m: the
# folders' README.md), intensities 0..255 scaled to [0, 1].
other_sensors() {
  local r=${STAL3D_REAL_DATA:-../shared/data/real} av2 k
  av2=$(ls -d "$r"/argoverse2_sensor/*/derived | head -n 1)
  # nuScenes keeps a point for every firing, those without a return within 0.5 m of the sensor, and
  # the ego car's body within 2 m: --min-range 2 leaves both out. Its fifth column is the ring.
  "$bin" dataset-stats --name "real nuScenes" --features 5 --intensity-scale 0.00392156862745098 --yaw-deg -90 \
    --min-range 2 --ring-column 4 --points "$r"/nuscenes_mini_demo/samples/LIDAR_TOP/*.pcd.bin --lidar-labels "$r/nuscenes_mini_demo/labels_lidar.txt" \
    --json "$out/stats_real_nuscenes.json" > "$out/stats_real_nuscenes.txt"
  "$bin" dataset-stats --name "real SUSTechPOINTS" --features 5 --intensity-scale 0.00392156862745098 --ring-column 4 \
    --points "$r/sustechpoints_example/derived/velodyne/000965.bin" \
    --lidar-labels "$r/sustechpoints_example/derived/label_lidar/000965.txt" \
    --json "$out/stats_real_sustech.json" > "$out/stats_real_sustech.txt"
  # Its rings are the sweep's laser_number column, which the derived points dropped
  # (tests/real_derived/README.md): lasers 0-31 the upper head, 32-63 the lower one.
  "$bin" dataset-stats --name "real Argoverse 2" --features 4 --intensity-scale 0.00392156862745098 --sensor-origin 1.35,0,1.64 \
    --points "$av2"/velodyne/315973157959879000.bin --lidar-labels "$av2"/label_ego/315973157959879000.txt \
    --ring-files tests/real_derived/argoverse2_315973157959879000.rings.u8 \
    --json "$out/stats_real_av2.json" > "$out/stats_real_av2.txt"
  for k in nuscenes_like nuscenes_like_urban lyft_like sustech_like_urban argoverse2_like_urban; do
    echo "== $k: simulating $frames frames into $data/$k (frames already there are kept)"
    simulate_cache "configs/domains/$k.json" "$data/$k" 2 "$frames"
    "$bin" dataset-stats "$data/$k" --beams-of "configs/domains/$k.json" --json "$out/stats_$k.json" > "$out/stats_$k.txt"
  done
  # KITTI's files carry no ring column but store their points ring by ring: the rings come from the
  # point order. The simulated KITTI presets' frames are the ones parts 1-2 use.
  "$bin" dataset-stats "$real" --rings-from-order --json "$out/stats_real_kitti_rings.json" > "$out/stats_real_kitti_rings.txt"
  for k in "${domains[@]}"; do
    echo "== $k: simulating $frames frames into $data/$k (frames already there are kept)"
    record_trained_on "$out/train_$k" "$data/$k"
    simulate_cache "configs/domains/$k.json" "$data/$k" 2 "$frames"
    "$bin" dataset-stats "$data/$k" --beams-of "configs/domains/$k.json" --json "$out/stats_${k}_beams.json" \
      > "$out/stats_${k}_beams.txt"
  done
  # The per-beam returns left to fit (the urban presets' beam_dropout was fitted this way; with the
  # curve in place the fit is the residual).
  for k in nuscenes_like nuscenes_like_urban; do
    "$bin" beam-dropout "$out/stats_real_nuscenes.json" "$out/stats_$k.json" \
      --json "$out/beam_fit_$k.json" > "$out/beam_fit_$k.txt"
  done
  for k in lyft_like sustech_like_urban; do
    "$bin" beam-dropout "$out/stats_real_sustech.json" "$out/stats_$k.json" \
      --json "$out/beam_fit_$k.json" > "$out/beam_fit_$k.txt"
  done
  # Argoverse 2's two heads interleave their beams as seen from the frame's origin: paired by cones.
  "$bin" beam-dropout "$out/stats_real_av2.json" "$out/stats_argoverse2_like_urban.json" --pair-by-cone \
    --json "$out/beam_fit_argoverse2_like_urban.json" > "$out/beam_fit_argoverse2_like_urban.txt"
  for k in "${domains[@]}"; do
    "$bin" beam-dropout "$out/stats_real_kitti_rings.json" "$out/stats_${k}_beams.json" \
      --json "$out/beam_fit_$k.json" > "$out/beam_fit_$k.txt"
  done
  # Pictures: each real sweep beside a simulated frame of its preset, same BEV window round the
  # sensor (+x forward, heights coloured as the sensor sees them); the real boxes are the label
  # files' without their class column.
  picture_pair() {  # tag points features labels preset sensor_origin
    local tag=$1 points=$2 features=$3 labels=$4 preset=$5 origin=$6
    grep -v '^#' "$labels" | awk '{$1 = ""; print}' > "$out/boxes_real_$tag.txt"
    "$bin" viz --points "$points" --features "$features" --boxes "$out/boxes_real_$tag.txt" --sensor-origin "$origin" \
      --range -30,70,-40,40 --ppm 6 --out "results/sim_realism_sensors_real_$tag.png" > /dev/null
    local f="$data/$preset/training"
    "$bin" viz --points "$f/velodyne/000000.bin" --labels "$f/label_2/000000.txt" --calib "$f/calib/000000.txt" \
      --range -30,70,-40,40 --ppm 6 --out "results/sim_realism_sensors_sim_$preset.png" > /dev/null
  }
  picture_pair av2 "$av2/velodyne/315973157959879000.bin" 4 "$av2/label_ego/315973157959879000.txt" argoverse2_like_urban 1.35,0,1.64
  picture_pair sustech "$r/sustechpoints_example/derived/velodyne/000965.bin" 5 \
    "$r/sustechpoints_example/derived/label_lidar/000965.txt" sustech_like_urban 0,0,0
  /usr/bin/python3 - "$out" "$frames" <<'PY'
import json, os, sys, datetime
sys.path.insert(0, "scripts/lib")
from realism_tables import beams_table, cones_table, stats_table
out, frames = sys.argv[1], int(sys.argv[2])
names = {"real_nuscenes": "real nuScenes (HDL-32E, 1 frame)", "nuscenes_like": "simulated nuscenes_like",
         "nuscenes_like_urban": "simulated nuscenes_like_urban",
         "real_sustech": "real SUSTechPOINTS (40 beams, 1 frame)", "lyft_like": "simulated lyft_like (40 beams)",
         "sustech_like_urban": "simulated sustech_like_urban (40 beams)",
         "real_av2": "real Argoverse 2 (2 x VLP-32C, 1 frame)",
         "argoverse2_like_urban": "simulated argoverse2_like_urban (2 x 32 beams)"}
stats = {k: json.load(open(f"{out}/stats_{k}.json")) for k in names}
L = ["# The other real sensors beside their simulated presets (issue 24)", "",
     f"Written by `scripts/sim_realism.sh --sensors-only` on {datetime.date.today()}: one real frame per sensor from "
     f"`../shared/data/real` (in its sensor's frame, +x forward, intensity scaled to [0, 1]) and {frames} simulated "
     "frames per preset (seed 2); front view, |azimuth| <= 45 deg, as for KITTI in `results/sim_realism.md`. "
     "Real classes count under KITTI's names where they mean the same (car, REGULAR_VEHICLE -> Car).", ""]
L += stats_table(names, stats)
L += ["", "BEV pictures, 100 x 80 m round the sensor (+x forward, up in the picture; labelled boxes green): "
      "the real Argoverse 2 sweep (moved from the ego frame to its upper head) and the real SUSTechPOINTS frame, "
      "each beside frame 0 of its preset.", "",
      "| real | simulated |", "|---|---|",
      "| ![real Argoverse 2](sim_realism_sensors_real_av2.png) | ![argoverse2_like_urban](sim_realism_sensors_sim_argoverse2_like_urban.png) |",
      "| ![real SUSTechPOINTS](sim_realism_sensors_real_sustech.png) | ![sustech_like_urban](sim_realism_sensors_sim_sustech_like_urban.png) |"]
L += ["", "## Returns per firing, beam by beam", "",
      "Each beam's returns over its firings per revolution (the firing step measured from the points), with "
      "the elevation it looks at as measured from the points: real rings from the files' ring column, simulated "
      "returns assigned to the nearest configured beam. Beams that look up miss into the sky; beams that look at "
      "the ground return unless the sensor loses them.", ""]
L += beams_table(names, stats)
def fit_table(real, keys, note=None):
    fits = {k: json.load(open(f"{out}/beam_fit_{k}.json")) for k in keys}
    note = note or f"{keys[-1]} carries the fitted curve, so its column is the residual"
    rows = ["", f"Beam dropout left to fit against the {real} (`stal3d beam-dropout`, beams at or below -3 deg; "
            f"{note}):", "",
            "| beam | real elevation | " + " | ".join(fits) + " |", "|---|---|" + "---|" * len(fits)]
    for b, e in enumerate(fits[keys[-1]]["real_elevation_deg"]):
        cells = [f"{f['beam_dropout'][b][1]:.3f}" if f["measured"][b] else "-" for f in fits.values()]
        rows.append(f"| {b} | {e:+.2f} | " + " | ".join(cells) + " |")
    return rows, fits
rows, fits = fit_table("real nuScenes frame", ("nuscenes_like", "nuscenes_like_urban"))
L += rows
rows, sustech_fits = fit_table("real SUSTechPOINTS frame", ("lyft_like", "sustech_like_urban"),
                               "sustech_like_urban has the measured beam table and no curve: the fit is at most 0.06, on one beam")
L += rows
fits.update(sustech_fits)
# Argoverse 2's two heads: each beam's own elevation and origin from the cone fit, real lasers
# against the preset's beams, and the dropout fit with the beams paired by those cones.
av2_names = {"real_av2": names["real_av2"], "argoverse2_like_urban": names["argoverse2_like_urban"]}
L += ["", "### Argoverse 2 beam by beam", "",
      "Each ring's cone, real and simulated: the real sweep's lasers 0-31 (the upper VLP-32C) lie on cones from "
      "its origin, lasers 32-63 (the lower one, upside down) from 0.11 m below it; the preset casts its two heads "
      "from there. Rows pair beams by their own elevation (the lower head's look lower from the frame's origin, "
      "where the two heads' beams interleave).", ""]
L += cones_table(av2_names, stats, by_own=True)
rows, av2_fits = fit_table("real Argoverse 2 sweep", ("argoverse2_like_urban",),
                           "beams paired by their cones (`--pair-by-cone`); argoverse2_like_urban carries the fitted "
                           "sector curves, so its column is the residual; rows in the preset's beam order, the "
                           "lower head from beam 32")
L += rows
fits.update(av2_fits)
kitti_names = {"real_kitti_rings": "real KITTI (HDL-64E, 3 frames; rings from the point order)",
               "kitti_like_beams": "simulated kitti_like", "kitti_like_urban_beams": "simulated kitti_like_urban"}
kitti = {k: json.load(open(f"{out}/stats_{k}.json")) for k in kitti_names}
L += ["", "### KITTI beam by beam", "",
      "The real KITTI files have no ring column; `dataset-stats --rings-from-order` recovers each point's ring "
      "from the order the files store them in (laser after laser, one revolution each from +x round to +x).", ""]
L += beams_table(kitti_names, kitti)
L += ["", "Each ring's cone (`dataset-stats`' fit of z = h + rho tan e over the ring's returns): the laser's own "
      "elevation e, the height h of its origin above the frame's and the rms of its returns' elevation about that "
      "cone. The real rings lie on their cones to the files' float precision; kitti_like casts every beam from the "
      "origin, kitti_like_urban from the measured origins (`sensor.beam_origin_height`).", ""]
L += cones_table(kitti_names, kitti)
rows, kitti_fits = fit_table("real KITTI frames", ("kitti_like", "kitti_like_urban"))
L += rows
fits.update(kitti_fits)
for k, v in kitti.items():
    stats[k] = {"beams": v["beams"]}
stats["beam_fits"] = fits
for v in stats.values():  # the per-frame gaps are the JSON's raw material, not a figure
    v.get("beams", {}).pop("azimuth_gaps", None)
if os.path.exists("results/sim_realism_sensors_reading.md"):
    L += ["", open("results/sim_realism_sensors_reading.md").read().rstrip()]
open("results/sim_realism_sensors.md.tmp", "w").write("\n".join(L) + "\n")
json.dump({"stats": stats, "frames": frames}, open("results/sim_realism_sensors.json.tmp", "w"), indent=1)
os.replace("results/sim_realism_sensors.md.tmp", "results/sim_realism_sensors.md")
os.replace("results/sim_realism_sensors.json.tmp", "results/sim_realism_sensors.json")
PY
  echo "wrote results/sim_realism_sensors.md and results/sim_realism_sensors.json"
}
if [[ $sensors_only == 1 ]]; then
  other_sensors
  exit 0
fi

ls "$real/training/velodyne" | sed -n 's/\.bin$//p' > "$out/real_ids.txt"
# A checkpoint on a real KITTI-layout set: detections, AP and counts, and one frame with them.
score_on() {  # name checkpoint root ids picture_frame picture
  rm -rf "$out/real_pred_$1"
  "$bin" --threads "$threads" infer --checkpoint "$2" --points "$3/training/velodyne" \
    --calib "$3/training/calib" --out "$out/real_pred_$1" > /dev/null
  "$bin" eval --gt "$3" --frames "$4" --pred "$out/real_pred_$1" --classes Car \
    --counts-at 0.3 "$score" 0.7 --counts-max-distance 51.2 --json "$out/real_eval_$1.json" > "$out/real_eval_$1.txt"
  "$bin" --threads "$threads" viz --points "$3/training/velodyne/$5.bin" --labels "$3/training/label_2/$5.txt" \
    --calib "$3/training/calib/$5.txt" --pred "$out/real_pred_$1/$5.txt" --range 0,60,-30,30 --out "$6" > /dev/null
}
score_on_real() {  # name checkpoint: on the real KITTI frames, with real frame 000002
  echo "== $1: the model on the real KITTI frames"
  score_on "$1" "$2" "$real" "$out/real_ids.txt" 000002 "results/sim_realism_real_000002_$1.png"
}
# The ceiling: the labels themselves as detections (score 1). The devkit samples its precision at
# the recall of each detection's score, so with few labelled cars even a perfect detector's AP is
# far below 100 (one moderate car: R40 0, R11 100 / 11).
score_labels() {  # name root ids
  echo "== the labels of $2 as detections: the AP a perfect detector gets on these frames"
  rm -rf "$out/real_pred_$1" && mkdir -p "$out/real_pred_$1"
  for f in "$2"/training/label_2/*.txt; do
    awk '$1 != "DontCare" { print $0, 1.0 }' "$f" > "$out/real_pred_$1/$(basename "$f")"
  done
  "$bin" eval --gt "$2" --frames "$3" --pred "$out/real_pred_$1" --classes Car \
    --counts-at 0.3 "$score" 0.7 --counts-max-distance 51.2 --json "$out/real_eval_$1.json" > "$out/real_eval_$1.txt"
}
"$bin" dataset-stats "$real" --json "$out/stats_real_kitti.json" > "$out/stats_real_kitti.txt"
for d in "${domains[@]}"; do
  echo "== $d: simulating $frames frames into $data/$d (frames already there are kept)"
  run="$out/train_$d"
  simulate_for_run "$run" "configs/domains/$d.json" "$data/$d" 2 "$frames"
  "$bin" dataset-stats "$data/$d" --json "$out/stats_$d.json" > "$out/stats_$d.txt"

  [[ -f $run/report.json ]] || echo "== $d: training the lite model on its labelled frames ($run)"
  train_on_cache "$run" "$data/$d" "realism_$d"
  score_on_real "$d" "$run/ckpt/pretrain_final.pt"
  "$bin" viz --points "$data/$d/training/velodyne/000000.bin" --labels "$data/$d/training/label_2/000000.txt" \
    --calib "$data/$d/training/calib/000000.txt" --range 0,60,-30,30 --out "results/sim_realism_sim_$d.png" > /dev/null
done

# A picture of the urban street's newer geometry: a cross street at 60 degrees (one frame of
# kitti_like_urban with an intersection forced; its moving cars are cast where each firing meets them).
cat > "$out/oblique_crossing.json" <<'JSON'
{"_base_": "../../configs/domains/kitti_like_urban.json",
 "scene": {"intersection_prob": 1.0, "intersection_angle_deg": [60, 60], "curve_prob": 0.0}}
JSON
rm -rf "$data/oblique_crossing"
"$bin" --threads "$threads" simulate --domain "$out/oblique_crossing.json" --frames 1 --seed 4 --out "$data/oblique_crossing" --no-progress > /dev/null
"$bin" viz --points "$data/oblique_crossing/training/velodyne/000000.bin" --labels "$data/oblique_crossing/training/label_2/000000.txt" \
  --calib "$data/oblique_crossing/training/calib/000000.txt" --range -40,40,-40,40 --out results/sim_realism_oblique_crossing.png > /dev/null

echo "== the sim -> real task: STAL3D from models/lite/source_ros.pt with the real frames as the target"
target=data/real_kitti
mkdir -p "$target/ImageSets"
ln -sfn "$(cd "$real" && pwd)/training" "$target/training"
cp "$out/real_ids.txt" "$target/ImageSets/train.txt"
cp "$out/real_ids.txt" "$target/ImageSets/val.txt"
run="$out/sim_to_real_stal3d"
simulate_for_run "$run" configs/domains/waymo_like.json "$data/waymo_like" 1 160
if [[ ! -f $run/report.json ]]; then
  resume=()
  [[ -f $run/ckpt/latest.txt ]] && resume=(--resume)
  "$bin" --threads "$threads" train --config configs/experiments/tasks/waymo_to_real_kitti.json --output "$run" \
    --set "source.set.root=$data/waymo_like" --set "target.set.root=$target" \
    --set "adapt.init_checkpoint=models/lite/source_ros.pt" --set "adapt.epochs=$adapt_epochs" \
    --set "adapt.pseudo_label.interval=1" --no-progress "${resume[@]}" > "$run.log" 2>&1 || { tail -n 20 "$run.log"; exit 1; }
fi
score_on_real zoo_source_ros models/lite/source_ros.pt
score_on_real sim_to_real_stal3d "$run/ckpt/adapt_final.pt"

score_labels labels "$real" "$out/real_ids.txt"

# Part 6: the other real sweeps as test sets, each for a model of its own sensor. They are labelled
# all round; the lite model looks 51.2 m ahead, so each sweep is imported twice, looking ahead and
# behind (stal3d import-frames --views 0,180), seen by its preset's synthetic camera, occlusion
# measured from the sweep's own points. The model: the recipe above, on 160 labelled frames of the
# preset. Layouts as in part 5 (other_sensors).
real_sweep() {  # name preset points labels import-options...
  local name=$1 preset=$2 points=$3 labels=$4 run="$out/train_$2"
  shift 4
  echo "== the real $name sweep, ahead and behind, as KITTI frames (data/real_$name)"
  rm -rf "data/real_$name"
  "$bin" import-frames --points "$points" --lidar-labels "$labels" --views 0,180 \
    --camera-of "configs/domains/$preset.json" --out "data/real_$name" "$@"
  "$bin" dataset-stats "data/real_$name" --json "$out/stats_real_${name}_views.json" > "$out/stats_real_${name}_views.txt"
  simulate_for_run "$run" "configs/domains/$preset.json" "$data/$preset" 2 "$frames"
  [[ -f $run/report.json ]] || echo "== $preset: training the lite model on its labelled frames ($run)"
  train_on_cache "$run" "$data/$preset" "realism_$preset"
  printf '000000\n000001\n' > "$out/real_${name}_ids.txt"
  echo "== $preset: the model on the real $name sweep"
  score_on "${name}_$preset" "$run/ckpt/pretrain_final.pt" "data/real_$name" "$out/real_${name}_ids.txt" 000000 \
    "results/sim_realism_real_${name}_ahead_$preset.png"
  "$bin" --threads "$threads" viz --points "data/real_$name/training/velodyne/000001.bin" \
    --labels "data/real_$name/training/label_2/000001.txt" --calib "data/real_$name/training/calib/000001.txt" \
    --pred "$out/real_pred_${name}_$preset/000001.txt" --range 0,60,-30,30 \
    --out "results/sim_realism_real_${name}_behind_$preset.png" > /dev/null
  score_labels "${name}_labels" "data/real_$name" "$out/real_${name}_ids.txt"
}
r=${STAL3D_REAL_DATA:-../shared/data/real}
av2=$(ls -d "$r"/argoverse2_sensor/*/derived | head -n 1)
real_sweep av2 argoverse2_like_urban "$av2"/velodyne/315973157959879000.bin "$av2"/label_ego/315973157959879000.txt \
  --intensity-scale 0.00392156862745098 --sensor-origin 1.35,0,1.64
real_sweep nuscenes nuscenes_like_urban \
  "$r"/nuscenes_mini_demo/samples/LIDAR_TOP/n015-2018-07-24-11-22-45+0800__LIDAR_TOP__1532402927647951.pcd.bin \
  "$r/nuscenes_mini_demo/labels_lidar.txt" --features 5 --intensity-scale 0.00392156862745098 --yaw-deg -90 --min-range 2
real_sweep sustech sustech_like_urban "$r/sustechpoints_example/derived/velodyne/000965.bin" \
  "$r/sustechpoints_example/derived/label_lidar/000965.txt" --features 5 --intensity-scale 0.00392156862745098

/usr/bin/python3 - "$out" "$score" "$frames" <<'PY'
import json, os, sys, datetime
sys.path.insert(0, "scripts/lib")
from realism_tables import stats_table
out, score, frames = sys.argv[1], float(sys.argv[2]), int(sys.argv[3])
names = {"real_kitti": "real KITTI (3 frames)", "kitti_like": "simulated kitti_like", "kitti_like_urban": "simulated kitti_like_urban"}
stats = {k: json.load(open(f"{out}/stats_{k}.json")) for k in names}
models = {"kitti_like": "simulated kitti_like (160 labelled frames)",
          "kitti_like_urban": "simulated kitti_like_urban (160 labelled frames)",
          "zoo_source_ros": "model zoo source_ros (simulated waymo_like, ROS)",
          "sim_to_real_stal3d": "the same + STAL3D on the real frames as target (sim -> real task)",
          "labels": "the labels themselves (a perfect detector: the ceiling on these frames)"}
evals = {k: json.load(open(f"{out}/real_eval_{k}.json")) for k in models}
sweeps = [("av2", "argoverse2_like_urban", "Argoverse 2 (two VLP-32C, Pittsburgh)"),
          ("nuscenes", "nuscenes_like_urban", "nuScenes (HDL-32E, Singapore)"),
          ("sustech", "sustech_like_urban", "SUSTechPOINTS (40 beams, Shenzhen)")]
sweep_models, sweep_evals = {}, {}
for name, preset, label in sweeps:
    sweep_models[f"{name}_{preset}"] = f"real {label}: simulated {preset} (160 labelled frames)"
    sweep_models[f"{name}_labels"] = f"real {label}: the labels themselves (the ceiling)"
sweep_evals = {k: json.load(open(f"{out}/real_eval_{k}.json")) for k in sweep_models}
sweep_stats = {name: json.load(open(f"{out}/stats_real_{name}_views.json")) for name, _, _ in sweeps}
L = ["# The simulator judged on real LiDAR (issue 24)", "",
     f"Written by `scripts/sim_realism.sh` on {datetime.date.today()}: {frames} simulated frames per domain (seed 2), "
     "the real KITTI frames of `../shared/data/real/kitti_object`. Every number below comes from "
     f"`{out}/*.json` (copied into `results/sim_realism.json`).", "",
     "## Realism statistics (front view, |azimuth| <= 45 deg)", ""]
L += stats_table(names, stats)
L += ["", "## Models trained only on simulated frames, run on the real KITTI frames", "",
      "Lite SECOND-IoU (1.6 m BEV cells, front 51.2 m); the first two rows: the demo's oracle recipe on 160 labelled simulated frames of the domain. "
      "KITTI AP (R40, moderate) over the real frames, and the counts at operating scores within 51.2 m (Car, BEV IoU 0.5; "
      "a false positive overlaps no labelled box, DontCare regions excuse).", "",
      "| trained on | Car AP_BEV / AP_3D @0.7 | @0.5 | found Car GT @0.5 (score 0.3 / %.1f / 0.7) | false positives per frame (0.3 / %.1f / 0.7) |" % (score, score),
      "|---|---|---|---|---|"]
def eval_rows(models, evals):
    rows = []
    for k, e in evals.items():
        f = e["flat"]
        def ap(suffix):
            return f"{f['Car_bev/moderate_R40' + suffix]:.2f} / {f['Car_3d/moderate_R40' + suffix]:.2f}"
        counts = [c for c in e.get("counts", []) if c["class"] == "Car"]
        found = " / ".join(f"{c['found_gt']} of {c['num_gt']}" for c in counts)
        fp = " / ".join(f"{c['false_positives_per_frame']:.1f}" for c in counts)
        rows.append(f"| {models[k]} | {ap('')} | {ap('_loose')} | {found} | {fp} |")
    return rows
L += eval_rows(models, evals)
L += ["", "Pictures: `results/sim_realism_real_000002_<domain>.png` (real frame 000002, labels green, the model's detections red), "
      "`results/sim_realism_sim_<domain>.png` (a simulated frame of the domain with its labels), "
      "`results/sim_realism_oblique_crossing.png` (kitti_like_urban with a cross street at 60 degrees, 80 x 80 m).", ""]
L += ["## Models trained only on simulated frames, run on the other real sweeps", "",
      "The sweeps of `../shared/data/real` other than KITTI's, each imported by `stal3d import-frames` as two KITTI "
      "frames in its sensor's frame, one looking ahead and one behind (the lite model sees 51.2 m ahead), each seen by "
      "its preset's synthetic camera; truncation from that camera, occlusion from the rays of the sweep's own points "
      "that reach each box or end before it. Car is REGULAR_VEHICLE / car / Car; buses and trucks keep their names, so "
      "a detection on them is a false positive, as on KITTI. Each model is the recipe above on 160 labelled frames of "
      "the sweep's own preset. The counts take every labelled Car within 51.2 m of the sensor in either view, ahead "
      "of it or not. Columns as above.", "",
      "| sweep: trained on | Car AP_BEV / AP_3D @0.7 | @0.5 | found Car GT @0.5 (score 0.3 / %.1f / 0.7) | false positives per frame (0.3 / %.1f / 0.7) |" % (score, score),
      "|---|---|---|---|---|"]
L += eval_rows(sweep_models, sweep_evals)
L += ["", "Pictures: `results/sim_realism_real_<sweep>_ahead_<preset>.png` and `..._behind_...` "
      "(the two views, labels green, the model's detections red).", ""]
# The written reading (results/sim_realism_reading.md) follows the tables.
if os.path.exists("results/sim_realism_reading.md"):
    L += [open("results/sim_realism_reading.md").read().rstrip(), ""]
open("results/sim_realism.md.tmp", "w").write("\n".join(L) + "\n")
json.dump({"stats": stats, "real_eval": evals, "real_sweep_eval": sweep_evals, "real_sweep_stats": sweep_stats,
           "frames": frames, "score": score}, open("results/sim_realism.json.tmp", "w"), indent=1)
os.replace("results/sim_realism.md.tmp", "results/sim_realism.md")
os.replace("results/sim_realism.json.tmp", "results/sim_realism.json")
PY
echo "wrote results/sim_realism.md and results/sim_realism.json"
other_sensors
