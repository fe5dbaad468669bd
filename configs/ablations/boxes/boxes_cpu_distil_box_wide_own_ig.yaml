# boxes_cpu_distil_box_wide with the filter also distilled along the histories the GNP's own
# information gain picks (DAgger, train.distil_own_ig_epochs): on boxes_cpu_distil_box_wide's sweep
# its fit to IBIS on the IG histories it picks itself was 3-5x worse than on random ones (filter-σ
# z² 0.082 against 0.030 at 10 grasps, 0.42 against 0.09 at 25; q too wide, σ ratio up to 1.25),
# and the filter's own IG histories (boxes_cpu_distil_box_ig) did not close the late gap. At
# epochs 40 and 80 of 120 the GNP as trained so far picks 4 histories of each training object's
# grasps (4,000 a round; IBIS@1,000 along them, about 9 min a round on two cores). The same
# sections as boxes_cpu_distil_box_wide.yaml but train.distil_own_ig_epochs and
# train.distil_own_ig_histories. Not trained yet (docs/results.md says when it is).
extends: ../../boxes_cpu.yaml
name: boxes_cpu_distil_box_wide_own_ig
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
  distil_own_ig_epochs: [40, 80]
  distil_own_ig_histories: 4
  epochs: 120
  lr_schedule: cosine
  patience: null
  checkpoint: last
evaluation:
  gnp_information_gain: linearised
  front_importance_samples: [32, 128, 512, 2048]
  pf_algorithms: [ibis, sis]
