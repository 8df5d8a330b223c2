# GoogleTest suites, the install/consumer check, the CLI smoke tests and (when Debian's python3-torch
# is present) the Python load_library check. Labels: `slow` for tests over ~30 s.
set(STAL3D_SHARED_DATA "${CMAKE_SOURCE_DIR}/../shared/data" CACHE PATH "shared fixture data (../shared/data)")

include(GoogleTest)
# Sanitizer builds (scripts/test.sh --sanitize) run 3-10x slower: a test's time limit is scaled
# there, so that a timeout stays a finding about time, not an artefact of the instrumentation.
if(STAL3D_SANITIZE)
  set(STAL3D_TEST_TIMEOUT 1800)
else()
  set(STAL3D_TEST_TIMEOUT 300)
endif()
# The test executables and the bench share one precompiled header: a 300 MB file and a minute of
# compile each, 4 GB of identical files in all when every suite had its own. The carrier links only
# LibTorch, so its definitions are ones every test target also has (the CLI links fmt, whose
# FMT_SHARED makes GCC refuse the CLI's header elsewhere; -Winvalid-pch names such a refusal).
add_executable(stal3d_test_pch EXCLUDE_FROM_ALL pch_carrier.cpp)
stal3d_configure_target(stal3d_test_pch)
target_link_libraries(stal3d_test_pch PRIVATE torch)
stal3d_use_torch_pch(stal3d_test_pch)
function(stal3d_use_test_pch target)
  if(STAL3D_USE_PCH)
    target_precompile_headers(${target} REUSE_FROM stal3d_test_pch)
  endif()
endfunction()

# One GoogleTest executable per area (so a half-written area does not block the others' builds),
# each test registered with ctest. `LINK libs...` links those layers instead of all of stal3d.
function(stal3d_add_test_suite name)
  cmake_parse_arguments(S "" "" "LINK" ${ARGN})
  if(NOT S_LINK)
    set(S_LINK stal3d)
  endif()
  add_executable(${name} test_main.cpp ${S_UNPARSED_ARGUMENTS})
  stal3d_configure_target(${name})
  stal3d_use_test_pch(${name})
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(${name} PRIVATE STAL3D_SHARED_DATA="${STAL3D_SHARED_DATA}"
                                             STAL3D_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  target_link_libraries(${name} PRIVATE ${S_LINK} GTest::gtest)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT ${STAL3D_TEST_TIMEOUT})
endfunction()

# Ops, sparse convolution, detector modules, trainers, configs.
stal3d_add_test_suite(stal3d_tests
  ops/test_iou3d.cpp
  ops/test_nms.cpp
  ops/test_voxelize.cpp
  ops/test_points_in_boxes.cpp
  ops/test_batch_norm_relu.cpp
  ops/test_point_ops.cpp
  ops/test_thread_count_independence.cpp
  sparse/test_sparse_conv.cpp
  sparse/test_sparse_conv_bf16.cpp
  sparse/test_sparse_modules.cpp
  modules/test_detector_parts.cpp
  modules/test_anchor_head_training.cpp
  modules/test_second_iou.cpp
  modules/test_loss_composer.cpp
  modules/test_precision.cpp
  modules/test_roi_head.cpp
  modules/test_stack_sa_module.cpp
  modules/test_voxel_set_abstraction.cpp
  modules/test_point_head_simple.cpp
  modules/test_pvrcnn_head.cpp
  modules/test_pvrcnn_head_loss.cpp
  modules/test_pv_rcnn.cpp
  trainers/test_one_cycle.cpp
  config/test_model_config.cpp
  config/test_experiment_config.cpp)

# The readers of outside data on the two bottom layers alone: scripts/test.sh builds this suite a
# second time under AddressSanitizer + UndefinedBehaviorSanitizer (build-sanitize-readers/), which
# takes minutes where the whole framework takes the better part of an hour.
stal3d_add_test_suite(stal3d_reader_tests
  data/test_kitti_io.cpp
  io/test_reader_mutations.cpp
  test_scratch_root.cpp
  LINK stal3d_core stal3d_data_files)

# The KITTI evaluation layer.
stal3d_add_test_suite(stal3d_eval_tests
  eval/test_kitti_eval.cpp
  eval/test_kitti_eval_real.cpp
  eval/test_eval_io_export.cpp
  eval/test_detection_counts.cpp
  eval/test_ap_ceiling.cpp
  eval/test_eval_bootstrap.cpp
  report/test_paper_tables.cpp
  report/test_student_t.cpp)

# The LiDAR domain simulator.
stal3d_add_test_suite(stal3d_sim_tests
  sim/test_sim_config.cpp
  sim/test_sim_sensor.cpp
  sim/test_sim_objects.cpp
  sim/test_sim_weather.cpp
  sim/test_sim_labels.cpp
  sim/test_sim_dataset.cpp
  sim/test_sim_clutter.cpp
  sim/test_sim_roundabout.cpp
  sim/test_sim_beam_stats.cpp
  sim/test_sim_frame_import.cpp
  sim/test_sim_intensity_map.cpp)

# STAL3D's adversarial parts, the Scale Filtering Module and DSNorm.
stal3d_add_test_suite(stal3d_adversarial_tests
  adversarial/test_gradient_reversal.cpp
  adversarial/test_feature_richness.cpp
  adversarial/test_adversarial_alignment.cpp
  adversarial/test_regressor_alignment.cpp
  adversarial/test_domain_batch_norm.cpp
  adversarial/test_scale_filtering.cpp
  adversarial/test_adversarial_config.cpp)

# The Trainer's building blocks: memory bank, pseudo-labels, progress bar, metrics log,
# plots. stb_image decodes the written PNGs.
stal3d_add_test_suite(stal3d_trainer_tests
  trainers/test_memory_bank.cpp
  trainers/test_pseudo_labels.cpp
  trainers/test_calibration.cpp
  trainers/test_progress_bar.cpp
  trainers/test_metrics_log.cpp
  trainers/test_tensorboard.cpp
  trainers/test_checkpoint.cpp
  trainers/test_model_zoo.cpp
  viz/test_html_scene.cpp
  trainers/test_line_plot.cpp
  trainers/test_trainer_run.cpp
  trainers/test_adaptation_methods.cpp
  trainers/test_run_folder.cpp
  trainers/test_experiment_smoke.cpp)
target_include_directories(stal3d_trainer_tests PRIVATE ${STAL3D_STB_INCLUDE_DIR})
target_link_libraries(stal3d_trainer_tests PRIVATE ${STAL3D_STB_LIBRARY})

# Data-parallel training with c10d / Gloo: real processes on loopback. The worker is one
# rank of the collective tests; the trainer tests run `stal3d train --nproc 2`.
add_executable(stal3d_dist_worker distributed/dist_worker_main.cpp)
stal3d_configure_target(stal3d_dist_worker)
stal3d_use_test_pch(stal3d_dist_worker)
target_include_directories(stal3d_dist_worker PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(stal3d_dist_worker PRIVATE stal3d)
target_compile_definitions(stal3d_dist_worker PRIVATE STAL3D_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
stal3d_add_test_suite(stal3d_dist_tests
  distributed/test_process_group.cpp
  distributed/test_dist_security.cpp
  distributed/test_distributed_trainer.cpp)
add_dependencies(stal3d_dist_tests stal3d_dist_worker stal3d_cli)
target_compile_definitions(stal3d_dist_tests PRIVATE STAL3D_DIST_WORKER="$<TARGET_FILE:stal3d_dist_worker>"
                                                     STAL3D_CLI="$<TARGET_FILE:stal3d_cli>")

# Faults: `stal3d train` killed with SIGKILL at random moments and resumed; a full disk mid-run.
stal3d_add_test_suite(stal3d_fault_tests faults/test_kill_anywhere.cpp faults/test_full_disk.cpp)
add_dependencies(stal3d_fault_tests stal3d_cli)
target_compile_definitions(stal3d_fault_tests PRIVATE STAL3D_CLI="$<TARGET_FILE:stal3d_cli>")

# The data pipeline: datasets, augmentations, collate, loader.
stal3d_add_test_suite(stal3d_data_tests
  data/test_dataset_config.cpp
  data/test_kitti_dataset.cpp
  data/test_custom_dataset.cpp
  data/test_bad_input.cpp
  data/test_augment.cpp
  data/test_collate_loader.cpp
  data/test_shard.cpp)

# The `stal3d` binary.
add_test(NAME cli.version COMMAND stal3d_cli --version)
set_tests_properties(cli.version PROPERTIES PASS_REGULAR_EXPRESSION "stal3d ${PROJECT_VERSION} \\(LibTorch")
add_test(NAME cli.ops_demo COMMAND stal3d_cli --threads 1 ops-demo
         --data "${STAL3D_SHARED_DATA}/real/kitti_object" --frame 000001
         --out "${CMAKE_CURRENT_BINARY_DIR}/cli_ops_demo")
set_tests_properties(cli.ops_demo PROPERTIES PASS_REGULAR_EXPRESSION "3 labelled objects.*Cyclist.*wrote")
add_test(NAME cli.bad_frame COMMAND stal3d_cli ops-demo --data "${CMAKE_CURRENT_BINARY_DIR}/missing")
set_tests_properties(cli.bad_frame PROPERTIES WILL_FAIL TRUE)
# `stal3d eval` on the 100 real KITTI val frames: Car R40 rows as the official devkit prints them
# (bbox 94.508156 / 89.626434 / 87.632210, 3d 80.064262 / 73.972305 / 68.855469).
set(_eval_sample "${STAL3D_SHARED_DATA}/real/kitti_eval_sample")
add_test(NAME cli.eval_kitti_sample
         COMMAND stal3d_cli --threads 1 eval --gt "${_eval_sample}/gt" --frames "${_eval_sample}/frame_ids.txt"
                 --pred "${_eval_sample}/det/data" --classes Car
                 --json "${CMAKE_CURRENT_BINARY_DIR}/cli_eval_sample.json")
set_tests_properties(cli.eval_kitti_sample PROPERTIES PASS_REGULAR_EXPRESSION
  "Car AP_R40@0.70, 0.70, 0.70:\nbbox AP:94\\.5082, 89\\.6264, 87\\.6322\nbev  AP:[0-9.]+, [0-9.]+, [0-9.]+\n3d   AP:80\\.0643, 73\\.9723, 68\\.8555")
# The same run says how far its matched boxes are off (the numbers: eval.MatchedBoxErrors).
add_test(NAME cli.eval_reports_box_errors
         COMMAND stal3d_cli --threads 1 eval --gt "${_eval_sample}/gt" --frames "${_eval_sample}/frame_ids.txt"
                 --pred "${_eval_sample}/det/data" --classes Car)
set_tests_properties(cli.eval_reports_box_errors PROPERTIES PASS_REGULAR_EXPRESSION
  "Car: [1-9][0-9]* of [1-9][0-9]* ground-truth boxes matched at BEV IoU 0\\.5; pred - gt: dl [-+][0-9.]+ dw [-+][0-9.]+ dh [-+][0-9.]+ m, centre height [-+][0-9.]+ m \\(mean \\|\\.\\| [0-9.]+\\); [0-9]+ of [1-9][0-9]* footprints at BEV IoU >= 0\\.7 miss 3-D IoU 0\\.7 by their height")
# The frame bootstrap of the same sample: the full-set AP first (the devkit's 3D moderate 73.97), and
# the sample paired with itself differs by exactly 0 on every draw; --paired-with alone is refused.
add_test(NAME cli.eval_bootstrap_paired_with_itself
         COMMAND stal3d_cli --threads 1 eval --gt "${_eval_sample}/gt" --frames "${_eval_sample}/frame_ids.txt"
                 --pred "${_eval_sample}/det/data" --classes Car --bootstrap 20 --bootstrap-seed 4
                 --paired-with "${_eval_sample}/det/data")
set_tests_properties(cli.eval_bootstrap_paired_with_itself PROPERTIES PASS_REGULAR_EXPRESSION
  "frame bootstrap: 20 resamples of the 100 frames \\(seed 4\\), Car moderate R40.*3D 73\\.97 \\(([1-9]|0\\.[1-9]|0\\.0[1-9])[0-9.]*, .*minus --pred: BEV \\+0\\.00 \\(0\\.00, \\[\\+0\\.00, \\+0\\.00\\]\\)  3D \\+0\\.00 \\(0\\.00")
add_test(NAME cli.eval_paired_without_bootstrap
         COMMAND stal3d_cli eval --gt "${_eval_sample}/gt" --frames "${_eval_sample}/frame_ids.txt"
                 --pred "${_eval_sample}/det/data" --classes Car --paired-with "${_eval_sample}/det/data")
set_tests_properties(cli.eval_paired_without_bootstrap PROPERTIES PASS_REGULAR_EXPRESSION "--paired-with needs --bootstrap")
# Two of those frames hold one valid moderate Car: even the labels themselves would score R40 0
# there, and eval says so (a 100-frame set prints no ceiling: the sample's above holds enough cars).
file(MAKE_DIRECTORY "${CMAKE_CURRENT_BINARY_DIR}/cli_eval_two")
add_test(NAME cli.eval_ceiling_setup COMMAND ${CMAKE_COMMAND} -E copy "${_eval_sample}/det/data/000001.txt"
         "${_eval_sample}/det/data/000002.txt" "${CMAKE_CURRENT_BINARY_DIR}/cli_eval_two/")
set_tests_properties(cli.eval_ceiling_setup PROPERTIES FIXTURES_SETUP cli_eval_two)
add_test(NAME cli.eval_ceiling COMMAND stal3d_cli --threads 1 eval --gt "${_eval_sample}/gt"
         --frames "${CMAKE_CURRENT_SOURCE_DIR}/eval/two_frame_ids.txt" --pred "${CMAKE_CURRENT_BINARY_DIR}/cli_eval_two" --classes Car)
set_tests_properties(cli.eval_ceiling PROPERTIES FIXTURES_REQUIRED cli_eval_two PASS_REGULAR_EXPRESSION
  "Car: AP ceiling on this ground truth \\(its labels as detections\\): moderate R40 BEV 0\\.00 / 3D 0\\.00, R11 BEV 9\\.09, from 1 valid moderate object")
set_tests_properties(cli.eval_kitti_sample PROPERTIES FAIL_REGULAR_EXPRESSION "AP ceiling")
add_test(NAME cli.eval_unknown_frame COMMAND stal3d_cli eval --gt "${_eval_sample}/gt"
         --frames "${CMAKE_CURRENT_SOURCE_DIR}/eval/two_frame_ids.txt" --pred "${_eval_sample}/det/data")
set_tests_properties(cli.eval_unknown_frame PROPERTIES PASS_REGULAR_EXPRESSION "not in the ground truth")
# `stal3d simulate` writes 2 kitti_like frames into a fresh folder of the build tree, a rerun finds
# them complete, and `stal3d dataset-stats` reads them back, as it reads the real KITTI frames.
set(_cli_sim_args simulate --domain "${CMAKE_SOURCE_DIR}/configs/domains/kitti_like.json"
    --frames 2 --seed 3 --rain-rate 10 --threads 2 --out "${CMAKE_CURRENT_BINARY_DIR}/cli_sim")
add_test(NAME cli.simulate_clean COMMAND ${CMAKE_COMMAND} -E rm -rf "${CMAKE_CURRENT_BINARY_DIR}/cli_sim")
set_tests_properties(cli.simulate_clean PROPERTIES FIXTURES_SETUP cli_sim_clean)
add_test(NAME cli.simulate COMMAND stal3d_cli ${_cli_sim_args})
set_tests_properties(cli.simulate PROPERTIES FIXTURES_REQUIRED cli_sim_clean FIXTURES_SETUP cli_sim
  PASS_REGULAR_EXPRESSION "simulated 2 frames of kitti_like into .*cli_sim \\(0 already complete\\), rain 10 mm/h")
add_test(NAME cli.simulate_resume COMMAND stal3d_cli ${_cli_sim_args})
set_tests_properties(cli.simulate_resume PROPERTIES FIXTURES_REQUIRED cli_sim
  PASS_REGULAR_EXPRESSION "simulated 0 frames of kitti_like into .*cli_sim \\(2 already complete\\)")
add_test(NAME cli.dataset_stats_sim
         COMMAND stal3d_cli dataset-stats "${CMAKE_CURRENT_BINARY_DIR}/cli_sim"
                 --json "${CMAKE_CURRENT_BINARY_DIR}/cli_sim_stats.json")
set_tests_properties(cli.dataset_stats_sim PROPERTIES FIXTURES_REQUIRED cli_sim DEPENDS cli.simulate_resume
  PASS_REGULAR_EXPRESSION
  "2 frames, points/frame [0-9]+.*\nCar +[0-9.]+ objects/frame")
add_test(NAME cli.dataset_stats_real COMMAND stal3d_cli dataset-stats "${STAL3D_SHARED_DATA}/real/kitti_object")
set_tests_properties(cli.dataset_stats_real PROPERTIES PASS_REGULAR_EXPRESSION
  "3 frames, points/frame 120848")
# The real nuScenes key frame (LIDAR_TOP frame: +y forward, 5 columns, intensity 0..255): its 8 cars.
set(_nusc "${STAL3D_SHARED_DATA}/real/nuscenes_mini_demo")
add_test(NAME cli.dataset_stats_nuscenes COMMAND stal3d_cli dataset-stats --name nuscenes
         --points "${_nusc}/samples/LIDAR_TOP/n015-2018-07-24-11-22-45+0800__LIDAR_TOP__1532402927647951.pcd.bin"
         --lidar-labels "${_nusc}/labels_lidar.txt" --features 5 --intensity-scale 0.00392156862745098 --yaw-deg -90)
set_tests_properties(cli.dataset_stats_nuscenes PROPERTIES PASS_REGULAR_EXPRESSION
  "nuscenes: 1 frames, points/frame 34688.*\nCar +8.00 objects/frame")
# Without the file's placeholders for firings without a return (within 2 m), beam by beam from its
# ring column: 32 rings, the highest at the HDL-32E datasheet's +10.67 deg.
add_test(NAME cli.dataset_stats_nuscenes_beams COMMAND stal3d_cli dataset-stats --name nuscenes
         --points "${_nusc}/samples/LIDAR_TOP/n015-2018-07-24-11-22-45+0800__LIDAR_TOP__1532402927647951.pcd.bin"
         --lidar-labels "${_nusc}/labels_lidar.txt" --features 5 --intensity-scale 0.00392156862745098 --yaw-deg -90
         --min-range 2 --ring-column 4 --json "${CMAKE_CURRENT_BINARY_DIR}/cli_nuscenes_beams.json")
set_tests_properties(cli.dataset_stats_nuscenes_beams PROPERTIES FIXTURES_SETUP cli_nuscenes_beams
  PASS_REGULAR_EXPRESSION "points/frame 26182.*beams: 32 with returns[^\n]*\n[^\n]*\n +0 +31 +10\\.[67][0-9]")
# The real Argoverse 2 sweep in the upper head's frame, its rings from the laser_number column kept
# apart (tests/real_derived): 64 rings, the highest the lower head's +25 deg beam (laser 63); a ring
# file for another sweep is refused for its length.
set(_av2 "${STAL3D_SHARED_DATA}/real/argoverse2_sensor/adcf7d18-0510-35b0-a2fa-b4cea13a6d76/derived")
set(_av2_rings "${CMAKE_SOURCE_DIR}/tests/real_derived/argoverse2_315973157959879000.rings.u8")
add_test(NAME cli.dataset_stats_av2_rings COMMAND stal3d_cli dataset-stats --name av2 --sensor-origin 1.35,0,1.64
         --points "${_av2}/velodyne/315973157959879000.bin" --lidar-labels "${_av2}/label_ego/315973157959879000.txt"
         --ring-files "${_av2_rings}")
set_tests_properties(cli.dataset_stats_av2_rings PROPERTIES
  PASS_REGULAR_EXPRESSION "beams: 64 with returns, firing step 0\\.19[0-9] deg[^\n]*\n[^\n]*\n +0 +63 +24\\.[0-9]+ [^\n]* 24\\.9[0-9] +-0\\.1[01]")
# The same sweep as a KITTI object root, looking ahead and behind: two frames of all its points and
# all 47 boxes, REGULAR_VEHICLE read as Car (the one at 171 m holds no point, in either view).
add_test(NAME cli.import_frames_av2_clean COMMAND ${CMAKE_COMMAND} -E rm -rf "${CMAKE_CURRENT_BINARY_DIR}/cli_av2_kitti")
set_tests_properties(cli.import_frames_av2_clean PROPERTIES FIXTURES_SETUP cli_av2_clean)
add_test(NAME cli.import_frames_av2 COMMAND stal3d_cli import-frames --sensor-origin 1.35,0,1.64 --views 0,180
         --points "${_av2}/velodyne/315973157959879000.bin" --lidar-labels "${_av2}/label_ego/315973157959879000.txt"
         --intensity-scale 0.00392156862745098 --camera-of "${CMAKE_SOURCE_DIR}/configs/domains/argoverse2_like_urban.json"
         --out "${CMAKE_CURRENT_BINARY_DIR}/cli_av2_kitti")
set_tests_properties(cli.import_frames_av2 PROPERTIES FIXTURES_REQUIRED cli_av2_clean FIXTURES_SETUP cli_av2_kitti
  PASS_REGULAR_EXPRESSION "wrote 2 KITTI-layout frames \\(1 sweeps x 2 views\\)")
add_test(NAME cli.import_frames_av2_stats COMMAND stal3d_cli dataset-stats "${CMAKE_CURRENT_BINARY_DIR}/cli_av2_kitti")
set_tests_properties(cli.import_frames_av2_stats PROPERTIES FIXTURES_REQUIRED cli_av2_kitti PASS_REGULAR_EXPRESSION
  "2 frames, points/frame 100660 \\+- 0.*\nCar +19\\.00 objects/frame[^\n]*, 2 with 0 points")
add_test(NAME cli.dataset_stats_ring_file_of_another_sweep COMMAND stal3d_cli dataset-stats --name nuscenes
         --points "${_nusc}/samples/LIDAR_TOP/n015-2018-07-24-11-22-45+0800__LIDAR_TOP__1532402927647951.pcd.bin"
         --lidar-labels "${_nusc}/labels_lidar.txt" --features 5 --ring-files "${_av2_rings}")
set_tests_properties(cli.dataset_stats_ring_file_of_another_sweep PROPERTIES PASS_REGULAR_EXPRESSION
  "argoverse2_315973157959879000.rings.u8: 100660 ring ids for the 34688 points of .*LIDAR_TOP__1532402927647951.pcd.bin, expected one uint8 per point")
# Real KITTI files carry no ring column: the rings come from their point order, 64 of them, the
# highest at about +3 deg seen from the sensor's origin; one way of telling beams apart at a time.
add_test(NAME cli.dataset_stats_kitti_rings COMMAND stal3d_cli dataset-stats "${STAL3D_SHARED_DATA}/real/kitti_object"
         --rings-from-order)
set_tests_properties(cli.dataset_stats_kitti_rings PROPERTIES
  PASS_REGULAR_EXPRESSION "beams: 64 with returns, firing step 0\\.16[0-9] deg[^\n]*\n[^\n]*\n +0 +0 +3\\.[0-9]")
add_test(NAME cli.dataset_stats_two_beam_sources COMMAND stal3d_cli dataset-stats "${STAL3D_SHARED_DATA}/real/kitti_object"
         --rings-from-order --beams-of "${CMAKE_SOURCE_DIR}/configs/domains/kitti_like.json")
set_tests_properties(cli.dataset_stats_two_beam_sources PROPERTIES
  PASS_REGULAR_EXPRESSION "one of --ring-column, --ring-files, --rings-from-order and --beams-of, not more")
# A simulated sensor fitted against itself needs no dropout; a real file's ring ids are not the
# simulator's beam index, and a file without beams is refused by name.
add_test(NAME cli.dataset_stats_sim_beams
         COMMAND stal3d_cli dataset-stats "${CMAKE_CURRENT_BINARY_DIR}/cli_sim" --beams-of "${CMAKE_SOURCE_DIR}/configs/domains/kitti_like.json"
                 --json "${CMAKE_CURRENT_BINARY_DIR}/cli_sim_beams.json")
set_tests_properties(cli.dataset_stats_sim_beams PROPERTIES FIXTURES_REQUIRED cli_sim FIXTURES_SETUP cli_sim_beams
  DEPENDS cli.simulate_resume PASS_REGULAR_EXPRESSION "beams: 64 with returns")
add_test(NAME cli.beam_dropout_self COMMAND stal3d_cli beam-dropout "${CMAKE_CURRENT_BINARY_DIR}/cli_sim_beams.json"
         "${CMAKE_CURRENT_BINARY_DIR}/cli_sim_beams.json")
set_tests_properties(cli.beam_dropout_self PROPERTIES FIXTURES_REQUIRED cli_sim_beams
  PASS_REGULAR_EXPRESSION "sensor.beam_dropout: \\[\\[0\\.0,0\\.0\\],\\[1\\.0,.*\\[63\\.0,0\\.0\\]\\]"
  FAIL_REGULAR_EXPRESSION "\\.0,0\\.0*[1-9]")
add_test(NAME cli.beam_dropout_rings COMMAND stal3d_cli beam-dropout "${CMAKE_CURRENT_BINARY_DIR}/cli_nuscenes_beams.json"
         "${CMAKE_CURRENT_BINARY_DIR}/cli_nuscenes_beams.json")
set_tests_properties(cli.beam_dropout_rings PROPERTIES FIXTURES_REQUIRED cli_nuscenes_beams
  PASS_REGULAR_EXPRESSION "beam ids do not follow the elevation \\(beam 31 at 10\\.6[0-9]* deg above beam 30")
add_test(NAME cli.beam_dropout_no_beams COMMAND stal3d_cli beam-dropout "${CMAKE_CURRENT_BINARY_DIR}/cli_nuscenes_beams.json"
         "${CMAKE_CURRENT_BINARY_DIR}/cli_sim_stats.json")
set_tests_properties(cli.beam_dropout_no_beams PROPERTIES FIXTURES_REQUIRED "cli_nuscenes_beams;cli_sim"
  DEPENDS cli.dataset_stats_sim PASS_REGULAR_EXPRESSION "cli_sim_stats.json has no \"beams\"")
# Simulated frames mapped onto themselves: the identity curve, inside their range and beyond it.
add_test(NAME cli.intensity_map_self COMMAND stal3d_cli intensity-map "${CMAKE_CURRENT_BINARY_DIR}/cli_sim_stats.json"
         "${CMAKE_CURRENT_BINARY_DIR}/cli_sim_stats.json")
set_tests_properties(cli.intensity_map_self PROPERTIES FIXTURES_REQUIRED cli_sim DEPENDS cli.dataset_stats_sim
  PASS_REGULAR_EXPRESSION "sensor.intensity_map: \\[\\[0\\.0,0\\.0\\],.*\\[0\\.3,0\\.3\\],.*\\[0\\.7,0\\.7\\],.*\\[1\\.0,1\\.0\\]\\]")
add_test(NAME cli.dataset_stats_unpaired COMMAND stal3d_cli dataset-stats --points a.bin --points b.bin --lidar-labels a.txt)
set_tests_properties(cli.dataset_stats_unpaired PROPERTIES PASS_REGULAR_EXPRESSION
  "dataset-stats: 2 --points but 1 --lidar-labels")

# train -> eval -> infer -> viz -> compare through the CLI on 4 simulated frames (2 train, 2 val),
# from the repository root as a user runs them; a second train into the same folder refuses.
set(_cli_run "${CMAKE_CURRENT_BINARY_DIR}/cli_train")
set(_cli_sim "${CMAKE_CURRENT_BINARY_DIR}/cli_train_sim")
add_test(NAME cli.train_clean COMMAND ${CMAKE_COMMAND} -E rm -rf "${_cli_run}" "${_cli_sim}")
set_tests_properties(cli.train_clean PROPERTIES FIXTURES_SETUP cli_train_clean)
add_test(NAME cli.train_simulate COMMAND stal3d_cli simulate --domain "${CMAKE_SOURCE_DIR}/configs/domains/kitti_like.json"
         --frames 4 --seed 5 --threads 1 --no-progress --out "${_cli_sim}")
set_tests_properties(cli.train_simulate PROPERTIES FIXTURES_REQUIRED cli_train_clean FIXTURES_SETUP cli_train_data)
add_test(NAME cli.train COMMAND stal3d_cli --threads 1 train --config configs/experiments/source_only.json
         --output "${_cli_run}" --set source.dataset=configs/datasets/kitti_like.json
         --set "source.set.root=${_cli_sim}" --set "target.set.root=${_cli_sim}" --set pretrain.epochs=1
         --set pretrain.batch_size=1 WORKING_DIRECTORY "${CMAKE_SOURCE_DIR}")
set_tests_properties(cli.train PROPERTIES FIXTURES_REQUIRED "cli_train_clean;cli_train_data" FIXTURES_SETUP cli_train
  PASS_REGULAR_EXPRESSION "pretrain done: [0-9]+ steps.*eval pretrain_final on kitti_like/val.*report: ")
add_test(NAME cli.train_refuses_existing_run COMMAND stal3d_cli train --config configs/experiments/source_only.json
         --output "${_cli_run}" --set "source.set.root=${_cli_sim}" --set "target.set.root=${_cli_sim}"
         WORKING_DIRECTORY "${CMAKE_SOURCE_DIR}")
set_tests_properties(cli.train_refuses_existing_run PROPERTIES FIXTURES_REQUIRED cli_train
  PASS_REGULAR_EXPRESSION "already holds a run.*--resume")
add_test(NAME cli.train_bad_key COMMAND stal3d_cli train --config configs/experiments/source_only.json
         --set pretrain.epoch=1 WORKING_DIRECTORY "${CMAKE_SOURCE_DIR}")
set_tests_properties(cli.train_bad_key PROPERTIES
  PASS_REGULAR_EXPRESSION "source_only.json: pretrain.epoch: unknown key")
add_test(NAME cli.eval_checkpoint COMMAND stal3d_cli --threads 1 eval --config configs/experiments/source_only.json
         --set "target.set.root=${_cli_sim}" --checkpoint "${_cli_run}/ckpt/pretrain_final.pt"
         --out "${_cli_run}/eval_cli" WORKING_DIRECTORY "${CMAKE_SOURCE_DIR}")
set_tests_properties(cli.eval_checkpoint PROPERTIES FIXTURES_REQUIRED "cli_train_data;cli_train"
  PASS_REGULAR_EXPRESSION "Car AP_R40@0.70, 0.70, 0.70:.*wrote .*eval_cli/result.json")
add_test(NAME cli.infer COMMAND stal3d_cli --threads 1 infer --checkpoint "${_cli_run}/ckpt/pretrain_final.pt"
         --points "${_cli_sim}/training/velodyne" --calib "${_cli_sim}/training/calib" --out "${_cli_run}/infer")
set_tests_properties(cli.infer PROPERTIES FIXTURES_REQUIRED "cli_train_data;cli_train"
  PASS_REGULAR_EXPRESSION "wrote [0-9]+ boxes for 4 frames to .*infer \\(KITTI result files\\)")
# The same checkpoint in bf16; where the CPU lacks AVX512-BF16 the error says so.
add_test(NAME cli.infer_bf16 COMMAND stal3d_cli --threads 1 infer --checkpoint "${_cli_run}/ckpt/pretrain_final.pt"
         --points "${_cli_sim}/training/velodyne" --out "${_cli_run}/infer_bf16" --precision bf16)
set_tests_properties(cli.infer_bf16 PROPERTIES FIXTURES_REQUIRED "cli_train_data;cli_train"
  PASS_REGULAR_EXPRESSION "wrote [0-9]+ boxes for 4 frames to .*infer_bf16 \\(LiDAR-frame lines\\)|precision bf16 needs a CPU with AVX512-BF16")
add_test(NAME cli.precision_unknown COMMAND stal3d_cli infer --checkpoint x.pt --points x --out x --precision fp16)
set_tests_properties(cli.precision_unknown PROPERTIES PASS_REGULAR_EXPRESSION "--precision: fp16 not in")
add_test(NAME cli.viz_frs COMMAND stal3d_cli --threads 1 viz --points "${_cli_sim}/training/velodyne/000000.bin"
         --labels "${_cli_sim}/training/label_2/000000.txt" --calib "${_cli_sim}/training/calib/000000.txt"
         --checkpoint "${_cli_run}/ckpt/pretrain_final.pt" --frs --out "${_cli_run}/frame.png")
set_tests_properties(cli.viz_frs PROPERTIES FIXTURES_REQUIRED "cli_train_data;cli_train"
  PASS_REGULAR_EXPRESSION "top-20% keeps 205 of 1024 BEV locations.*wrote .*frame.png")
add_test(NAME cli.compare COMMAND stal3d_cli compare --run "a=${_cli_run}" --run "b=${_cli_run}"
         --out "${_cli_run}/table")
set_tests_properties(cli.compare PROPERTIES FIXTURES_REQUIRED cli_train
  PASS_REGULAR_EXPRESSION "\\| a \\| [0-9.]+ / [0-9.]+ \\|.*wrote .*table.md")
# The closed gap on one class; the same run as source-only and oracle has no gap to close.
add_test(NAME cli.compare_gap_class COMMAND stal3d_cli compare --run "a=${_cli_run}" --run "b=${_cli_run}"
         --source-only a --oracle b --gap-class Car)
set_tests_properties(cli.compare_gap_class PROPERTIES FIXTURES_REQUIRED cli_train
  PASS_REGULAR_EXPRESSION "\\| a \\| .* n/a / n/a \\|.*of Car\\.")
# Hand-made reports: a gap that rounds to zero prints +0.0 %, and an oracle below source-only is flagged.
set(_cmp "${CMAKE_CURRENT_SOURCE_DIR}/cli_fixtures/compare")
add_test(NAME cli.compare_flags_a_weak_oracle COMMAND stal3d_cli compare --run "source=${_cmp}/source"
         --run "oracle=${_cmp}/oracle" --run "model=${_cmp}/model" --source-only source --oracle oracle --gap-class Car)
set_tests_properties(cli.compare_flags_a_weak_oracle PROPERTIES PASS_REGULAR_EXPRESSION
  "\\| model \\| 40.00 / 15.00 \\| 40.00 / 15.00 \\| \\+0.0 % / \\+50.0 % \\|.*oracle is below source-only in AP_BEV \\(Car\\)")
add_test(NAME cli.compare_bad_gap_class COMMAND stal3d_cli compare --run "a=${_cli_run}" --source-only a --oracle a
         --gap-class Truck)
set_tests_properties(cli.compare_bad_gap_class PROPERTIES
  PASS_REGULAR_EXPRESSION "--gap-class Truck: not a class of the runs" FIXTURES_REQUIRED cli_train)

add_test(NAME cli.compare_run_without_mean COMMAND stal3d_cli compare --run "model=${_cmp}/model" --run "bare=${_cmp}/no_mean")
set_tests_properties(cli.compare_run_without_mean PROPERTIES
  PASS_REGULAR_EXPRESSION "--run bare=.*no_mean: its AP has no numeric 'mean' bev / 3d figures")

# --curves: each run's AP at every evaluation (JSON and PNG); refusals by name.
add_test(NAME cli.compare_curves
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/scripts/compare_curves_script.sh $<TARGET_FILE:stal3d_cli>
                 ${CMAKE_CURRENT_BINARY_DIR}/compare_curves)

# `stal3d export` (the model zoo's files): the exported weights evaluate to the run's own AP, and
# `compare` reads the evaluation folder beside run folders.
add_test(NAME cli.export COMMAND stal3d_cli export --checkpoint "${_cli_run}/ckpt/pretrain_final.pt"
         --out "${_cli_run}/zoo/source_only.pt")
set_tests_properties(cli.export PROPERTIES FIXTURES_REQUIRED cli_train FIXTURES_SETUP cli_export
  PASS_REGULAR_EXPRESSION "exported .*pretrain_final.pt .* to .*zoo/source_only.pt: [0-9.]+ MB \\(the checkpoint was")
add_test(NAME cli.eval_exported COMMAND stal3d_cli --threads 1 eval --config configs/experiments/source_only.json
         --set "target.set.root=${_cli_sim}" --checkpoint "${_cli_run}/zoo/source_only.pt"
         --out "${_cli_run}/eval_exported" WORKING_DIRECTORY "${CMAKE_SOURCE_DIR}")
set_tests_properties(cli.eval_exported PROPERTIES FIXTURES_REQUIRED "cli_train_data;cli_export"
  FIXTURES_SETUP cli_eval_exported PASS_REGULAR_EXPRESSION "wrote .*eval_exported/result.json")
add_test(NAME cli.export_same_ap COMMAND ${CMAKE_COMMAND} -DEVAL=${_cli_run}/eval_exported -DRUN=${_cli_run}
         -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/check_same_ap.cmake)
set_tests_properties(cli.export_same_ap PROPERTIES FIXTURES_REQUIRED cli_eval_exported
  PASS_REGULAR_EXPRESSION "same AP for 4 entries")
add_test(NAME cli.compare_eval_folder COMMAND stal3d_cli compare --run "zoo=${_cli_run}/eval_exported"
         --run "run=${_cli_run}" --run "none=${_cli_run}/ckpt")
set_tests_properties(cli.compare_eval_folder PROPERTIES FIXTURES_REQUIRED cli_eval_exported
  PASS_REGULAR_EXPRESSION "none=.*ckpt holds neither a run's report.json nor an evaluation's summary.json")
add_test(NAME cli.compare_with_eval_folder COMMAND stal3d_cli compare --run "zoo=${_cli_run}/eval_exported"
         --run "run=${_cli_run}")
set_tests_properties(cli.compare_with_eval_folder PROPERTIES FIXTURES_REQUIRED cli_eval_exported
  PASS_REGULAR_EXPRESSION "\\| zoo \\| [0-9.]+ / [0-9.]+ \\|.*\\| run \\| [0-9.]+ / [0-9.]+ \\|")

# An outside project builds against the installed package (find_package(stal3d) + stal3d::stal3d).
add_test(NAME install.consumer
         COMMAND ${CMAKE_COMMAND}
           -DBUILD_DIR=${CMAKE_BINARY_DIR}
           -DCONSUMER_SOURCE=${CMAKE_CURRENT_SOURCE_DIR}/consumer
           -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/consumer_check
           -DSHARED_DATA=${STAL3D_SHARED_DATA}
           -DSANITIZED=${STAL3D_SANITIZE}
           -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/check_consumer.cmake)
set_tests_properties(install.consumer PROPERTIES LABELS slow TIMEOUT 900 RUN_SERIAL TRUE)

# The Debian package (cmake/Stal3dPackage.cmake): declared dependencies, contents, and the CLI run
# from the unpacked package.
find_program(STAL3D_DPKG_DEB dpkg-deb)
if(STAL3D_DPKG_DEB)
  add_test(NAME package.deb
           COMMAND ${CMAKE_COMMAND}
             -DBUILD_DIR=${CMAKE_BINARY_DIR}
             -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/deb_check
             -DSHARED_DATA=${STAL3D_SHARED_DATA}
             -DVERSION=${PROJECT_VERSION}
             -P ${CMAKE_CURRENT_SOURCE_DIR}/package/check_deb.cmake)
  set_tests_properties(package.deb PROPERTIES LABELS slow TIMEOUT 900 RUN_SERIAL TRUE)
endif()

# scripts/paper_tables.sh --quick on one Stage-I and one Stage-II row, on this machine and on
# "another" with only the archive: init records, retraining, reproduction check, pairing.
add_test(NAME scripts.paper_tables
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/scripts/paper_tables_script.sh ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}
                 ${CMAKE_CURRENT_BINARY_DIR}/paper_tables_script)
set_tests_properties(scripts.paper_tables PROPERTIES LABELS slow TIMEOUT 600)

# scripts/schedule_pilot.sh's summary of hand-made runs: finals, paired differences, late swing and
# the centre height error through `stal3d eval`; its refusals.
add_test(NAME scripts.schedule_pilot
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/scripts/schedule_pilot_script.sh ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}
                 ${CMAKE_CURRENT_BINARY_DIR}/schedule_pilot_script)
set_tests_properties(scripts.schedule_pilot PROPERTIES TIMEOUT 120)

# scripts/variant_pilot.sh's summary of hand-made runs: finals, paired differences, minutes and the
# final models' vertical fit through the build's eval; its refusals.
add_test(NAME scripts.variant_pilot
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/scripts/variant_pilot_script.sh ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}
                 ${CMAKE_CURRENT_BINARY_DIR}/variant_pilot_script)
set_tests_properties(scripts.variant_pilot PROPERTIES TIMEOUT 120)

# scripts/grow_target.sh with the real simulator: a target grown from 10 to 16 frames keeps its frames
# and its val split; a source frame the simulator does not repeat is refused.
add_test(NAME scripts.grow_target
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/scripts/grow_target_script.sh ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}
                 ${CMAKE_CURRENT_BINARY_DIR}/grow_target_script)
set_tests_properties(scripts.grow_target PROPERTIES TIMEOUT 120)

# scripts/seed_split_pilot.sh's summary of hand-made (seed, data_seed) runs from one start: the two
# arms' spread, the benchmark's, the repeated pair; training with a stand-in; its refusals.
add_test(NAME scripts.seed_split_pilot
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/scripts/seed_split_pilot_script.sh ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}
                 ${CMAKE_CURRENT_BINARY_DIR}/seed_split_pilot_script)
set_tests_properties(scripts.seed_split_pilot PROPERTIES TIMEOUT 120)

# scripts/diag/bank_rounds.py on hand-made round records: fresh and bank true positives per round,
# the later rounds against round 0, a task folder walked, its refusals.
add_test(NAME scripts.bank_rounds
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/scripts/bank_rounds_script.sh ${CMAKE_SOURCE_DIR}
                 ${CMAKE_CURRENT_BINARY_DIR}/bank_rounds_script)
set_tests_properties(scripts.bank_rounds PROPERTIES TIMEOUT 120)

# scripts/lib/sim_cache.sh with the real simulator: a cache folder follows an edit of its preset and
# the model trained on its old frames is forgotten.
add_test(NAME scripts.sim_cache
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/scripts/sim_cache_script.sh ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}
                 ${CMAKE_CURRENT_BINARY_DIR}/sim_cache_script)
set_tests_properties(scripts.sim_cache PROPERTIES TIMEOUT 120)

# scripts/lib/freeze_binaries.sh's copy of the CLI and its libraries runs by hand (LD_LIBRARY_PATH
# unset) on its own libraries: the build's RUNPATH starts with $ORIGIN (cmake/Stal3dInstall.cmake).
add_test(NAME scripts.frozen_binaries
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/scripts/frozen_binaries_script.sh ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}
                 ${CMAKE_CURRENT_BINARY_DIR}/frozen_binaries_script ${STAL3D_SHARED_DATA})
set_tests_properties(scripts.frozen_binaries PROPERTIES TIMEOUT 120)

# The set-up refuses to start a build on a disk without room for it, and says how much is free.
add_test(NAME scripts.setup_refuses_full_disk COMMAND bash ${CMAKE_SOURCE_DIR}/scripts/setup.sh)
set_tests_properties(scripts.setup_refuses_full_disk PROPERTIES
  ENVIRONMENT "STAL3D_MIN_FREE_MB=1000000000;STAL3D_BUILD_DIR=${CMAKE_CURRENT_BINARY_DIR}/setup_not_built"
  PASS_REGULAR_EXPRESSION "setup: only [0-9]+ MB free on the disk of /.*; the build and tests need 1000000000 MB"
  FAIL_REGULAR_EXPRESSION "Configuring|Building")

# Python sees the same ops through torch.ops.load_library (Debian's python3-torch, same 1.13).
find_program(STAL3D_SYSTEM_PYTHON python3 PATHS /usr/bin NO_DEFAULT_PATH)
# Not in sanitizer builds: an uninstrumented python3 cannot load an ASan-instrumented library
# ("ASan runtime does not come first"), which says nothing about the library.
if(STAL3D_SYSTEM_PYTHON AND NOT STAL3D_SANITIZE)
  add_test(NAME python.load_library
           COMMAND ${STAL3D_SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/python/test_load_library.py
                   $<TARGET_FILE:stal3d_ops>)
  # Exit code 77: python3-torch is not installed on this machine.
  set_tests_properties(python.load_library PROPERTIES SKIP_RETURN_CODE 77)
endif()

# `stal3d viz --html`: the 3-D page of a real KITTI frame with its labels.
add_test(NAME cli.viz_html COMMAND stal3d_cli viz --points "${STAL3D_SHARED_DATA}/real/kitti_object/training/velodyne/000001.bin"
         --labels "${STAL3D_SHARED_DATA}/real/kitti_object/training/label_2/000001.txt"
         --calib "${STAL3D_SHARED_DATA}/real/kitti_object/training/calib/000001.txt"
         --html "${CMAKE_CURRENT_BINARY_DIR}/cli_viz/000001.html")
set_tests_properties(cli.viz_html PROPERTIES PASS_REGULAR_EXPRESSION
  "wrote [^ ]*000001.html \\(120268 points, 3 ground-truth boxes, 0 predictions, 3-D view\\)")
# A frame in another frame than its sensor's (Argoverse 2's ego frame) is drawn round the sensor:
# --sensor-origin moves the points and the --boxes by the same offset; KITTI labels it refuses.
file(WRITE "${CMAKE_CURRENT_BINARY_DIR}/cli_viz/ego_box.txt" "11.35 2 1.64 4 2 1.5 0.25\n")
add_test(NAME cli.viz_sensor_origin COMMAND sh -c "\"$0\" viz --points \"$1\" --boxes \"$2/ego_box.txt\" --sensor-origin 1.35,2,1.64 --html \"$2/ego.html\" && grep -o '\\[10\\.0,0\\.0,0\\.0,4\\.0,2\\.0,1\\.5,0\\.25\\]' \"$2/ego.html\""
         $<TARGET_FILE:stal3d_cli> "${STAL3D_SHARED_DATA}/real/kitti_object/training/velodyne/000001.bin" "${CMAKE_CURRENT_BINARY_DIR}/cli_viz")
set_tests_properties(cli.viz_sensor_origin PROPERTIES PASS_REGULAR_EXPRESSION "1 ground-truth boxes.*\n\\[10\\.0,0\\.0,0\\.0,4\\.0,2\\.0,1\\.5,0\\.25\\]")
add_test(NAME cli.viz_sensor_origin_with_kitti_labels COMMAND stal3d_cli viz --points "${STAL3D_SHARED_DATA}/real/kitti_object/training/velodyne/000001.bin"
         --labels "${STAL3D_SHARED_DATA}/real/kitti_object/training/label_2/000001.txt"
         --calib "${STAL3D_SHARED_DATA}/real/kitti_object/training/calib/000001.txt" --sensor-origin 1,0,0)
set_tests_properties(cli.viz_sensor_origin_with_kitti_labels PROPERTIES PASS_REGULAR_EXPRESSION
  "--sensor-origin moves the points and --boxes of another frame")

# The CLI tests that read ../shared/data/real do not run (ctest shows them "Disabled") in a clone
# without it; the GoogleTest cases skip themselves, naming the folder (STAL3D_REQUIRE_REAL_DATA).
foreach(_real kitti_object:cli.ops_demo kitti_object:cli.dataset_stats_real nuscenes_mini_demo:cli.dataset_stats_nuscenes
              nuscenes_mini_demo:cli.dataset_stats_nuscenes_beams nuscenes_mini_demo:cli.beam_dropout_rings
              nuscenes_mini_demo:cli.beam_dropout_no_beams
              kitti_object:cli.viz_html kitti_eval_sample:cli.eval_kitti_sample
              kitti_eval_sample:cli.eval_unknown_frame argoverse2_sensor:cli.dataset_stats_av2_rings
              nuscenes_mini_demo:cli.dataset_stats_ring_file_of_another_sweep kitti_object:cli.viz_sensor_origin
              kitti_object:cli.viz_sensor_origin_with_kitti_labels)
  string(REPLACE ":" ";" _real "${_real}")
  list(GET _real 0 _folder)
  list(GET _real 1 _test)
  if(NOT EXISTS "${STAL3D_SHARED_DATA}/real/${_folder}")
    message(STATUS "${_test} disabled: ${STAL3D_SHARED_DATA}/real/${_folder} is not there")
    set_tests_properties(${_test} PROPERTIES DISABLED TRUE)
  endif()
endforeach()

if(STAL3D_BUILD_BENCH)
  add_executable(stal3d_bench bench/bench_main.cpp bench/bench_sparse_conv.cpp bench/bench_eval.cpp
                              bench/bench_sim.cpp bench/bench_detector.cpp bench/bench_pv_rcnn.cpp bench/bench_data.cpp
                              bench/bench_dist.cpp bench/bench_memory.cpp bench/bench_train_memory.cpp)
  stal3d_configure_target(stal3d_bench)
  target_compile_definitions(stal3d_bench PRIVATE STAL3D_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
                                                 STAL3D_CLI="$<TARGET_FILE:stal3d_cli>")
  add_dependencies(stal3d_bench stal3d_cli)
  stal3d_use_test_pch(stal3d_bench)
  target_link_libraries(stal3d_bench PRIVATE stal3d CLI11::CLI11 ${STAL3D_DNNL_LIBRARY})
endif()

# Layers only point down: every include of the tree, and a fixture with an upward include that the
# check must name.
add_test(NAME layers.includes_point_down
         COMMAND ${CMAKE_COMMAND} -DROOT=${CMAKE_SOURCE_DIR} -P ${CMAKE_CURRENT_SOURCE_DIR}/layers/check_layers.cmake)
add_test(NAME layers.upward_include_is_named
         COMMAND ${CMAKE_COMMAND} -DROOT=${CMAKE_CURRENT_SOURCE_DIR}/layers/upward_fixture
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/layers/check_layers.cmake)
set_tests_properties(layers.upward_include_is_named PROPERTIES PASS_REGULAR_EXPRESSION
  "stal3d/data/reads_the_trainer.h \\(data\\) includes stal3d/trainers/trainer.h \\(train\\)")
# The KITTI file readers live in stal3d/data/ but form the layer below it (data_files).
add_test(NAME layers.reader_including_the_data_layer_is_named
         COMMAND ${CMAKE_COMMAND} -DROOT=${CMAKE_CURRENT_SOURCE_DIR}/layers/upward_fixture
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/layers/check_layers.cmake)
set_tests_properties(layers.reader_including_the_data_layer_is_named PROPERTIES PASS_REGULAR_EXPRESSION
  "stal3d/data/frame_ids.h \\(data_files\\) includes stal3d/data/dataset.h \\(data\\)")
