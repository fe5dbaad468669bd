# shapenet_cpu's data, observation model and filters, with the encoder trained as a neural
# posterior estimator of that observation model (train.objective: posterior, docs/design.md §5):
# synthetic histories of up to 25 grasps on the training geometries, θ from each one's prior box,
# labels from the frozen decoder, −log q(θ | D_t) at every prefix. Its belief is the one-pass
# posterior (no importance weights), so an update is one encoder pass, and information gain is
# the mutual information under q's sigma points (design §7: one decoder pass over 10 latents). The
# front (design §8) puts it beside the same encoder with 32-2,048 importance draws and IBIS and
# SIS at 10-10,000 particles.
extends: ../../shapenet_cpu.yaml
name: shapenet_cpu_posterior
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
  gnp_importance_samples: 0
  gnp_information_gain: unscented
  front_importance_samples: [32, 128, 512, 2048]
  particle_counts: [10, 100, 1000, 10000]
  pf_algorithms: [ibis, sis]
