# shapenet_cpu_distil with boxes_cpu_distil_box's q and schedule: a full-covariance Gaussian in the
# logit coordinates of each object's prior box (model.encoder_covariance: full,
# model.encoder_support: prior_box; docs/design.md §5), 120 epochs on a cosine to the last epoch's
# weights. The same sections as shapenet_cpu_distil.yaml but those (tests/test_configs.py).
extends: ../../shapenet_cpu.yaml
name: shapenet_cpu_distil_box
model:
  encoder_pool: max_mean
  encoder_head_widths: [128, 128]
  encoder_covariance: full
  encoder_support: prior_box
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
  gnp_importance_samples: 0
  gnp_information_gain: linearised
  front_importance_samples: [32, 128, 512, 2048]
  particle_counts: [10, 100, 1000, 10000]
  pf_algorithms: [ibis, sis]
