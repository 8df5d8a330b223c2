# libstal3d.so: the framework (I/O, visualisation, runtime; later data, eval, trainers).
add_library(stal3d SHARED
  common/runtime.cpp
  common/atomic_file.cpp
  common/crc32c.cpp
  common/progress_bar.cpp
  common/resident_memory.cpp
  io/point_cloud_io.cpp
  io/input_limits.cpp
  viz/bev_image.cpp
  viz/bitmap_font.cpp
  viz/line_plot.cpp
  viz/html_scene.cpp
  ${CMAKE_CURRENT_BINARY_DIR}/web_assets.cpp
  data/kitti_calib.cpp
  data/kitti_label.cpp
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
  data/augment/pipeline.cpp
  config/json_reader.cpp
  config/model_config.cpp
  config/adversarial_config.cpp
  config/config_loader.cpp
  config/experiment_config.cpp
  eval/difficulty.cpp
  eval/overlaps.cpp
  eval/kitti_eval.cpp
  eval/eval_io.cpp
  eval/eval_table.cpp
  eval/prediction_export.cpp
  eval/closed_gap.cpp
  eval/box_errors.cpp
  report/paper_tables.cpp
  sim/domain_config.cpp
  sim/primitives.cpp
  sim/object_models.cpp
  sim/scene.cpp
  sim/ray_caster.cpp
  sim/weather.cpp
  sim/sensor_model.cpp
  sim/labels.cpp
  sim/kitti_writer.cpp
  sim/simulator.cpp
  sim/dataset_stats.cpp)
add_library(stal3d::stal3d ALIAS stal3d)
include(Stal3dWebAssets)
stal3d_embed_web_assets("${CMAKE_CURRENT_BINARY_DIR}/web_assets.cpp")
set_source_files_properties("${CMAKE_CURRENT_BINARY_DIR}/web_assets.cpp" PROPERTIES SKIP_PRECOMPILE_HEADERS ON)
set_target_properties(stal3d PROPERTIES EXPORT_NAME stal3d VERSION ${PROJECT_VERSION}
                                        SOVERSION ${PROJECT_VERSION_MAJOR})
stal3d_configure_target(stal3d)
stal3d_use_torch_pch(stal3d)
find_library(STAL3D_STB_LIBRARY stb REQUIRED)
find_path(STAL3D_STB_INCLUDE_DIR stb_image_write.h PATH_SUFFIXES stb REQUIRED)
target_include_directories(stal3d PRIVATE ${STAL3D_STB_INCLUDE_DIR})
target_link_libraries(stal3d PUBLIC stal3d_ops torch Eigen3::Eigen nlohmann_json::nlohmann_json
                             PRIVATE OpenMP::OpenMP_CXX ${STAL3D_STB_LIBRARY} fmt::fmt)

add_executable(stal3d_cli
  cli/main.cpp
  cli/ops_demo_command.cpp
  cli/eval_command.cpp
  cli/simulate_command.cpp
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

install(TARGETS stal3d EXPORT stal3dTargets
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(TARGETS stal3d_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
