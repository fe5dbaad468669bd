# shapenet_cpu_200_test (the recommended GNP, 200 test objects) with a set encoder that pools its
# grasps' features by both their max (the paper's) and their mean and count (docs/design.md §5,
# "set pooling"). Same dataset and observation model. Measured: it trains as well as the max
# (best validation BCE 0.234 against 0.235) and its IG leads random at every step from 2 to 10
# (+0.03 ... +0.09; the max pool trails at 2, 3 and 5); its gap to the 10,000-particle filter
# halves at 5-6 grasps (-0.039 / -0.031 in medians against -0.088 / -0.078) and stays about -0.03
# from 8 on, and the posterior on random grasps is as far from the filter's as the max pool's
# (docs/research-log.md, "Results on shapenet_cpu").
extends: ../../base/shapenet_cpu_200_test.yaml
name: shapenet_cpu_pool_max_mean
model:
  encoder_pool: max_mean
train:
  epochs: 60
  dynamics_weight: 30.0
  synthetic_fraction: 0.5
  from_observation: frozen
evaluation:
  gnp_samples: 512
