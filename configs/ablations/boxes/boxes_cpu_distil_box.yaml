# boxes_cpu_distil_full with q on each object's prior box (model.encoder_support: prior_box): the
# full-covariance Gaussian lives in the box's logit coordinates and is mapped to the latent by a
# scaled sigmoid, and the distillation fits it to the moments of the filter's particles there.
# Replaying boxes_cpu_distil_long's IG grasps on 100 test objects, the moment-matched Gaussian of
# IBIS@1,000's particles in those coordinates predicted within 0.006 of the particles from 2
# grasps on (within 0.001 from 8), the one in the latent trailed them by 0.013 at 2-5 grasps
# (docs/results.md, "What q's family costs on Boxes"). The same sections as
# boxes_cpu_distil_long.yaml but model.encoder_covariance and model.encoder_support.
extends: ../../boxes_cpu.yaml
name: boxes_cpu_distil_box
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
  gnp_information_gain: linearised
  front_importance_samples: [32, 128, 512, 2048]
  pf_algorithms: [ibis, sis]
