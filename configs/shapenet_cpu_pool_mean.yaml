# shapenet_cpu_200_test (the recommended GNP, 200 test objects) with a set encoder that pools its
# grasps' features by their mean and count instead of the paper's max, so that agreeing evidence
# narrows the posterior as it does the filter's (docs/design.md §5, "set pooling"). Same dataset
# and observation model.
extends: shapenet_cpu_200_test.yaml
name: shapenet_cpu_pool_mean
model:
  encoder_pool: mean
