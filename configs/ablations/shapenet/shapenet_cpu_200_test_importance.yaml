# shapenet_cpu_200_test (the paper's max-pool encoder, same dataset and observation model) with the
# importance-weighted posterior of shapenet_cpu_pool_max_mean_importance: 2,048 draws from the
# encoder's q (widened 1.5x) weighted by the decoder's likelihood of the history under the particle
# filter's prior box (docs/design.md §6, "importance-weighted posterior"). A second encoder,
# trained separately, to tell whether the weights' parity with the filter holds beyond one training.
# Measured: within 0.012 of IBIS@10,000 in medians at every step from 5 grasps (paired within
# 0.004, every interval containing 0), IG ahead of random at 2-10 (README, "A second encoder").
extends: ../../base/shapenet_cpu_200_test.yaml
name: shapenet_cpu_200_test_importance
train:
  epochs: 60
  dynamics_weight: 30.0
  synthetic_fraction: 0.5
  from_observation: frozen
evaluation:
  gnp_samples: 512
  gnp_importance_samples: 2048
