# The trainers are part of libstal3d.so.
target_sources(stal3d PRIVATE
  optim/one_cycle.cpp
  pseudo_label/pseudo_label_set.cpp
  pseudo_label/thresholds.cpp
  pseudo_label/memory_bank.cpp
  pseudo_label/round_file.cpp
  pseudo_label/quality.cpp
  pseudo_label/calibration.cpp
  logging/metrics_log.cpp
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
  distributed/auth_store.cpp
  distributed/process_group.cpp
  distributed/local_launcher.cpp
  trainer.cpp)
