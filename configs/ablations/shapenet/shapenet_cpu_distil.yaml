# shapenet_cpu_posterior's posterior-estimator GNP with the particle filter distilled into it on
# real histories (train.distil_weight, docs/design.md §5): before training, IBIS@1,000 runs over
# 8 random orderings of 25 of each training object's labelled grasps, and every batch adds the
# cross-entropy of q from its posterior at each prefix to the synthetic histories' NLL. On the
# simulator's labels the plain posterior estimator trailed the filter by 0.02-0.03 (the
# observation model is misspecified there; docs/results.md). Information gain is the linearised
# one (design §7: the decoder's logit linearised in z at q's mean, one decoder pass at one latent).
# 40 epochs without early stopping: validation BCE is a noisy monitor of a posterior fit (stopped
# at 8-17 epochs, q's mean was still 0.4 filter-σ off on its own training histories at 25 grasps).
# The model, train and evaluation sections repeat shapenet_cpu_posterior.yaml's (an ablation
# extends no other ablation) and add the distillation; tests/test_configs.py checks that the two
# differ only there.
extends: ../../shapenet_cpu.yaml
name: shapenet_cpu_distil
model:
  encoder_pool: max_mean
  encoder_head_widths: [128, 128]
train:
  objective: posterior
  synthetic_fraction: 0.0
  histories_per_epoch: 16384
  history_batch_size: 64
  history_grasps: 25
  distil_weight: 1.0
  distil_particles: 1000
  distil_histories: 8
  epochs: 40
  patience: null
evaluation:
  gnp_importance_samples: 0
  gnp_information_gain: linearised
  front_importance_samples: [32, 128, 512, 2048]
  particle_counts: [10, 100, 1000, 10000]
  pf_algorithms: [ibis, sis]
