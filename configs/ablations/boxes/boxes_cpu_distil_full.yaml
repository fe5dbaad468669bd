# boxes_cpu_distil_long with a full-covariance q (model.encoder_covariance: full): the encoder's
# head also gives the 10 entries of a Cholesky factor under its diagonal, and the distillation
# fits it to the filter's full posterior covariance. The moment-matched diagonal Gaussian of
# IBIS@1,000's particles lost 0.018 AP at 5 grasps on Boxes, the full-covariance one 0.009
# (docs/results.md, "What q's family costs on Boxes"): a diagonal q cannot carry the
# mass-friction correlation of the posterior after a few grasps. The same sections as
# boxes_cpu_distil_long.yaml but model.encoder_covariance (tests/test_configs.py).
extends: ../../boxes_cpu.yaml
name: boxes_cpu_distil_full
model:
  encoder_pool: max_mean
  encoder_head_widths: [128, 128]
  encoder_covariance: full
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
