# boxes_cpu_distil_last trained twice as long, its learning rate decayed along a cosine to 0
# (train.lr_schedule): at 60 epochs of a constant rate the distillation loss was still falling
# and the held-out fit probe still improving (z² 0.18 -> 0.14 at 25 grasps from epoch 24 to 60).
# The same sections as boxes_cpu_distil.yaml (tests/test_configs.py checks that the two differ
# only in name, train.epochs, train.lr_schedule and train.checkpoint).
extends: ../../boxes_cpu.yaml
name: boxes_cpu_distil_long
model:
  encoder_pool: max_mean
  encoder_head_widths: [128, 128]
train:
  objective: posterior
  synthetic_fraction: 0.0
  histories_per_epoch: 16384
  history_batch_size: 64
  history_grasps: 25
  distil_weight: 1.0
  distil_particles: 1000
  distil_histories: 8
  epochs: 120
  lr_schedule: cosine
  patience: null
  checkpoint: last
evaluation:
  gnp_information_gain: linearised
  front_importance_samples: [32, 128, 512, 2048]
  pf_algorithms: [ibis, sis]
