# shapenet_cpu_200_test (the recommended GNP, 200 test objects) with a set encoder that pools its
# grasps' features by both their max (the paper's) and their mean and count (docs/design.md §5,
# "set pooling"). Same dataset and observation model.
extends: shapenet_cpu_200_test.yaml
name: shapenet_cpu_pool_max_mean
model:
  encoder_pool: max_mean
