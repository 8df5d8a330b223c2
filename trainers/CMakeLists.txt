# The trainers: the Trainer's stages and parts, pseudo-labels, checkpoints, evaluation runs,
# logging and data-parallel training.
stal3d_add_layer(stal3d_train EXPORT_NAME train
  SOURCES
    optim/one_cycle.cpp
    pseudo_label/pseudo_label_set.cpp
    pseudo_label/thresholds.cpp
    pseudo_label/memory_bank.cpp
    pseudo_label/round_file.cpp
    pseudo_label/quality.cpp
    pseudo_label/calibration.cpp
    logging/metrics_log.cpp
    logging/metrics_plots.cpp
    logging/epoch_summary.cpp
    logging/tensorboard_writer.cpp
    logging/tensorboard_mirror.cpp
    pseudo_label/pseudo_label_round.cpp
    checkpoint/checkpoint.cpp
    checkpoint/checkpoint_model.cpp
    checkpoint/run_lock.cpp
    evaluation/evaluate_model.cpp
    evaluation/evaluate_checkpoint.cpp
    evaluation/predict_frame.cpp
    evaluation/bev_snapshot.cpp
    distributed/dist_options.cpp
    distributed/hmac_sha256.cpp
    distributed/job_secret.cpp
    distributed/auth_store_wire.cpp
    distributed/auth_store_server.cpp
    distributed/auth_store.cpp
    distributed/process_group.cpp
    distributed/local_launcher.cpp
    distributed/replicas.cpp
    run/run_folder.cpp
    checkpoint/checkpoint_set.cpp
    adaptation/adversarial_method.cpp
    adaptation/dsnorm_method.cpp
    adaptation/adaptation_methods.cpp
    stage/training_run.cpp
    stage/run_evaluation.cpp
    stage/epoch_loop.cpp
    stage/pseudo_label_step.cpp
    stage/pretrain_stage.cpp
    stage/adapt_stage.cpp
    trainer.cpp
  PUBLIC stal3d_config stal3d_eval stal3d_data stal3d_nn stal3d_core)
