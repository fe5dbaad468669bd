# boxes_cpu_distil_box_wide with four times the distilled filter's histories (32 orderings of 25
# grasps of each training object, 32,000 histories): the wide GNP's fit to the filter on its own
# training histories (filter-σ z² 0.011 / 0.021 / 0.054 at 5 / 10 / 25 grasps) is better than on
# held-out objects (0.013 / 0.030 / 0.092), and its distillation term flattened from the 24th of
# 120 epochs: is the late error in how often it sees the same eight orderings of an object? The
# same sections as boxes_cpu_distil_box_wide.yaml but train.distil_histories.
extends: ../../boxes_cpu.yaml
name: boxes_cpu_distil_box_wide_32
model:
  encoder_pool: max_mean
  encoder_widths: [256, 256]
  encoder_head_widths: [256, 256]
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
  distil_histories: 32
  epochs: 120
  lr_schedule: cosine
  patience: null
  checkpoint: last
evaluation:
  gnp_information_gain: linearised
  front_importance_samples: [32, 128, 512, 2048]
  pf_algorithms: [ibis, sis]
