# A miniature of boxes_cpu_distil_box_wide for a one-sitting test of distilling on the GNP's own
# information-gain histories (its sibling boxes_mini_distil_wide_own_ig.yaml): 60 training
# geometries x 4 dynamics, 25 test geometries x 4, no candidate pool (no sweep: the training's
# probe measures the fit to IBIS on random and on the GNP's own IG histories of the test objects'
# 200 evaluation grasps), 40 epochs of 8,192 histories. The same model and loss as
# boxes_cpu_distil_box_wide.yaml.
extends: ../../boxes_cpu.yaml
name: boxes_mini_distil_wide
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
  epochs: 40
  lr_schedule: cosine
  patience: null
  checkpoint: last
evaluation:
  gnp_information_gain: linearised
