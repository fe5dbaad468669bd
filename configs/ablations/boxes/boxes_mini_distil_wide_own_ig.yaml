# boxes_mini_distil_wide with the filter also distilled along the histories the GNP's own
# information gain picks (train.distil_own_ig_epochs): at epochs 14 and 27 of 40 the GNP as
# trained so far picks 4 histories of each training object's grasps (960 a round). The same
# sections as boxes_mini_distil_wide.yaml but train.distil_own_ig_epochs and
# train.distil_own_ig_histories.
extends: ../../boxes_cpu.yaml
name: boxes_mini_distil_wide_own_ig
families:
  - name: boxes
    train_geometries: 60
    test_geometries: 25
    dynamics_per_geometry: 4
grasps:
  pool_per_object: 0
model:
  encoder_pool: max_mean
  encoder_widths: [256, 256]
  encoder_head_widths: [256, 256]
  encoder_covariance: full
  encoder_support: prior_box
train:
  objective: posterior
  synthetic_fraction: 0.0
  histories_per_epoch: 8192
  history_batch_size: 64
  history_grasps: 25
  distil_weight: 1.0
  distil_particles: 1000
  distil_histories: 8
  distil_own_ig_epochs: [14, 27]
  distil_own_ig_histories: 4
  epochs: 40
  lr_schedule: cosine
  patience: null
  checkpoint: last
evaluation:
  gnp_information_gain: linearised
