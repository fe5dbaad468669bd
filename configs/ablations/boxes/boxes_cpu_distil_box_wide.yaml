# boxes_cpu_distil_box with twice the encoder's width (per-grasp MLP and head 256 × 256): on
# boxes_cpu_distil_box_ig's training run the distillation term flattened from the 24th of 120
# epochs (7.84 -> 7.50) while the one-pass GNP's held-out fit worsened with the history's length
# (filter-σ z² 0.019 / 0.041 / 0.130 at 5 / 10 / 25 grasps) — is the encoder too small for narrow
# posteriors? The per-grasp cost of an update stays a few dense rows (docs/design.md §6). The same
# sections as boxes_cpu_distil_box.yaml but model.encoder_widths and model.encoder_head_widths.
extends: ../../boxes_cpu.yaml
name: boxes_cpu_distil_box_wide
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
  distil_histories: 8
  epochs: 120
  lr_schedule: cosine
  patience: null
  checkpoint: last
evaluation:
  gnp_information_gain: linearised
  front_importance_samples: [32, 128, 512, 2048]
  pf_algorithms: [ibis, sis]
