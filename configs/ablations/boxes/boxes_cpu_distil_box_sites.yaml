# boxes_cpu_distil_box with Bayesian aggregation of per-grasp Gaussian sites in the encoder
# (model.encoder_pool: max_mean_sites, docs/design.md §5): q's precision is a prior precision plus
# a rank-one precision per grasp, summed, and the head corrects that Gaussian. On
# boxes_cpu_distil_box(_ig) the one-pass GNP's fit worsened with the history's length (filter-σ
# z² 0.019 / 0.041 / 0.130 at 5 / 10 / 25 grasps) and it trailed IBIS@10,000 by 0.010-0.013 from 15
# grasps on: the mean-pooled head must learn how the posterior narrows with evidence, which the
# sites' summed precision does by construction. The same sections as boxes_cpu_distil_box.yaml
# but model.encoder_pool.
extends: ../../boxes_cpu.yaml
name: boxes_cpu_distil_box_sites
model:
  encoder_pool: max_mean_sites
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
