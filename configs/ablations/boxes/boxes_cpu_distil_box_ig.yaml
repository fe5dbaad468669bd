# boxes_cpu_distil_box with half of the distilled filter's histories picked by the filter's own
# information gain (train.distil_ig_fraction): at test time the GNP's information gain picks the
# grasps, and on boxes_cpu_distil_box's sweep the one-pass GNP trailed IBIS@10,000 by 0.011-0.013
# at 15-25 grasps (docs/results.md, "configs/ablations/boxes/boxes_cpu_distil_box.yaml"), on
# histories unlike the random orderings its targets followed. The same sections as
# boxes_cpu_distil_box.yaml but train.distil_ig_fraction.
extends: ../../boxes_cpu.yaml
name: boxes_cpu_distil_box_ig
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
  distil_ig_fraction: 0.5
  epochs: 120
  lr_schedule: cosine
  patience: null
  checkpoint: last
evaluation:
  gnp_information_gain: linearised
  front_importance_samples: [32, 128, 512, 2048]
  pf_algorithms: [ibis, sis]
