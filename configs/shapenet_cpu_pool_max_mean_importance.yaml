# shapenet_cpu_pool_max_mean (max + mean set pooling, same dataset, observation model and GNP)
# with an importance-weighted posterior: after each grasp, 2,048 draws from the encoder's q
# (widened 1.5x) weighted by the decoder's likelihood of the history under the particle filter's
# prior box make the GNP's predictions (docs/design.md §6, "importance-weighted posterior").
extends: shapenet_cpu_pool_max_mean.yaml
name: shapenet_cpu_pool_max_mean_importance
evaluation:
  gnp_importance_samples: 2048
