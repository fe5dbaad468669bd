# boxes_cpu's data, observation model and filters, with the encoder trained as a neural posterior
# estimator of that observation model (train.objective: posterior, docs/design.md §5), as
# ../shapenet/shapenet_cpu_posterior.yaml: one-pass belief, information gain under q's sigma points, and the
# front (design §8) beside it: the same encoder with 32-2,048 importance draws, IBIS and SIS at
# 10-10,000 particles.
extends: ../../boxes_cpu.yaml
name: boxes_cpu_posterior
model:
  encoder_pool: max_mean
  encoder_head_widths: [128, 128]
train:
  objective: posterior
  synthetic_fraction: 0.0
  histories_per_epoch: 16384
  history_batch_size: 64
  history_grasps: 25
evaluation:
  gnp_information_gain: unscented
  front_importance_samples: [32, 128, 512, 2048]
  pf_algorithms: [ibis, sis]
