# shapenet_cpu_pool_max_mean (max + mean set pooling, same dataset, observation model and GNP)
# with an importance-weighted posterior: after each grasp, 2,048 draws from the encoder's q
# (widened 1.5x) weighted by the decoder's likelihood of the history under the particle filter's
# prior box make the GNP's predictions (docs/design.md §6, "importance-weighted posterior").
# Measured (186 scored test objects): within 0.017 of the 10,000-particle filter replaying its
# grasps in median AP at every step from 5 on (paired within 0.004), IG ahead of random at 2-10
# grasps by +0.02 ... +0.09 (docs/research-log.md, "Results on shapenet_cpu").
extends: ../../base/shapenet_cpu_200_test.yaml
name: shapenet_cpu_pool_max_mean_importance
model:
  encoder_pool: max_mean
train:
  epochs: 60
  dynamics_weight: 30.0
  synthetic_fraction: 0.5
  from_observation: frozen
evaluation:
  gnp_samples: 512
  gnp_importance_samples: 2048
