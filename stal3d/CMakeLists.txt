# The framework's layers below the nn modules and above them (modules/ and trainers/ add theirs).
# Each layer is a shared library that links only the layers below it; stal3d::stal3d is the
# umbrella that consumers link.
include(Stal3dWebAssets)
stal3d_embed_web_assets("${CMAKE_CURRENT_BINARY_DIR}/web_assets.cpp")
set_source_files_properties("${CMAKE_CURRENT_BINARY_DIR}/web_assets.cpp" PROPERTIES SKIP_PRECOMPILE_HEADERS ON)
find_library(STAL3D_STB_LIBRARY stb REQUIRED)
find_path(STAL3D_STB_INCLUDE_DIR stb_image_write.h PATH_SUFFIXES stb REQUIRED)

# Runtime set-up, atomic files, progress, point files, strict JSON, pictures.
stal3d_add_layer(stal3d_core EXPORT_NAME core
  SOURCES
    common/runtime.cpp
    common/atomic_file.cpp
    common/crc32c.cpp
    common/progress_bar.cpp
    common/resident_memory.cpp
    common/string_printf.cpp
    io/point_cloud_io.cpp
    io/input_limits.cpp
    io/json_reader.cpp
    io/layered_json.cpp
    viz/bev_image.cpp
    viz/bitmap_font.cpp
    viz/line_plot.cpp
    viz/html_scene.cpp
    ${CMAKE_CURRENT_BINARY_DIR}/web_assets.cpp
  PUBLIC torch Eigen3::Eigen nlohmann_json::nlohmann_json
  PRIVATE ${STAL3D_STB_LIBRARY})
target_include_directories(stal3d_core PRIVATE ${STAL3D_STB_INCLUDE_DIR})

# The files of the KITTI layout (labels, calibrations, split lists): readers of outside data that
# need nothing above core, a layer of their own so that CI's sanitizer pass over the readers
# (scripts/test.sh) builds in minutes instead of instrumenting the whole framework.
stal3d_add_layer(stal3d_data_files EXPORT_NAME data_files
  SOURCES
    data/kitti_calib.cpp
    data/kitti_label.cpp
    data/frame_ids.cpp
  PUBLIC stal3d_core)

# Datasets, augmentation, collation into the detector's batch.
stal3d_add_layer(stal3d_data EXPORT_NAME data
  SOURCES
    data/camera_view.cpp
    data/frame.cpp
    data/dataset_config.cpp
    data/dataset.cpp
    data/kitti_dataset.cpp
    data/custom_dataset.cpp
    data/collate.cpp
    data/data_loader.cpp
    data/shard.cpp
    data/augment/random.cpp
    data/augment/box_points.cpp
    data/augment/world_flip.cpp
    data/augment/world_rotation.cpp
    data/augment/world_scaling.cpp
    data/augment/object_scaling.cpp
    data/augment/object_rotation.cpp
    data/augment/object_size_normalization.cpp
    data/augment/gt_database.cpp
    data/augment/gt_sampling.cpp
    data/augment/augmentation_config.cpp
    data/augment/pipeline.cpp
  PUBLIC stal3d_data_files stal3d_core stal3d_nn stal3d_ops)

# The KITTI evaluation and the prediction export.
stal3d_add_layer(stal3d_eval EXPORT_NAME eval
  SOURCES
    eval/difficulty.cpp
    eval/overlaps.cpp
    eval/kitti_eval.cpp
    eval/eval_io.cpp
    eval/eval_table.cpp
    eval/prediction_export.cpp
    eval/closed_gap.cpp
    eval/box_errors.cpp
    eval/detection_counts.cpp
    eval/ap_ceiling.cpp
    eval/bootstrap.cpp
  PUBLIC stal3d_data)

# The LiDAR simulator.
stal3d_add_layer(stal3d_sim EXPORT_NAME sim
  SOURCES
    sim/domain_config.cpp
    sim/primitives.cpp
    sim/object_models.cpp
    sim/street_layout.cpp
    sim/street_clutter.cpp
    sim/volume_scatter.cpp
    sim/scene.cpp
    sim/cross_street.cpp
    sim/road_curve.cpp
    sim/roundabout.cpp
    sim/ray_caster.cpp
    sim/weather.cpp
    sim/sensor_model.cpp
    sim/labels.cpp
    sim/kitti_writer.cpp
    sim/simulator.cpp
    sim/realism_stats.cpp
    sim/lidar_frame.cpp
    sim/frame_import.cpp
    sim/dataset_stats.cpp
    sim/beam_stats.cpp
  PUBLIC stal3d_data)

# Model and experiment configs -> typed options.
stal3d_add_layer(stal3d_config EXPORT_NAME config
  SOURCES
    config/model_config.cpp
    config/pv_rcnn_config.cpp
    config/adversarial_config.cpp
    config/config_loader.cpp
    config/experiment_config.cpp
  PUBLIC stal3d_data stal3d_eval stal3d_nn)

# The paper's tables from finished runs.
stal3d_add_layer(stal3d_report EXPORT_NAME report
  SOURCES
    report/paper_tables.cpp
    report/student_t.cpp
  PUBLIC stal3d_train
  PRIVATE fmt::fmt)
# fmt's FMT_SHARED would make the shared precompiled header unusable for this one file.
set_source_files_properties(report/paper_tables.cpp PROPERTIES SKIP_PRECOMPILE_HEADERS ON)

add_library(stal3d INTERFACE)
add_library(stal3d::stal3d ALIAS stal3d)
set_target_properties(stal3d PROPERTIES EXPORT_NAME stal3d)
target_link_libraries(stal3d INTERFACE stal3d_ops stal3d_core stal3d_data_files stal3d_nn stal3d_data stal3d_eval stal3d_sim
                                       stal3d_config stal3d_train stal3d_report)

add_executable(stal3d_cli
  cli/main.cpp
  cli/ops_demo_command.cpp
  cli/eval_command.cpp
  cli/simulate_command.cpp
  cli/import_command.cpp
  cli/lidar_frame_options.cpp
  cli/train_command.cpp
  cli/infer_command.cpp
  cli/viz_command.cpp
  cli/compare_command.cpp
  cli/paper_tables_command.cpp
  cli/export_command.cpp
  cli/precision_option.cpp)
set_target_properties(stal3d_cli PROPERTIES OUTPUT_NAME stal3d)
stal3d_configure_target(stal3d_cli)
stal3d_use_torch_pch(stal3d_cli)
target_link_libraries(stal3d_cli PRIVATE stal3d CLI11::CLI11 fmt::fmt)

install(TARGETS stal3d EXPORT stal3dTargets)
install(TARGETS stal3d_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
