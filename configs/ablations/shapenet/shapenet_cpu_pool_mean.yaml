# shapenet_cpu_200_test (the recommended GNP, 200 test objects) with a set encoder that pools its
# grasps' features by their mean and count instead of the paper's max, so that agreeing evidence
# narrows the posterior as it does the filter's (docs/design.md §5, "set pooling"). Same dataset
# and observation model. Measured: it does not train; the validation BCE stalled at 0.71-0.78
# from epoch 9 to 31 (the max pool's: 0.25 by epoch 25), and the training was stopped; likely a
# mean dilutes the few grasps that rule out a CoM among the many that agree (README, "Results on
# shapenet_cpu").
extends: ../../base/shapenet_cpu_200_test.yaml
name: shapenet_cpu_pool_mean
model:
  encoder_pool: mean
train:
  epochs: 60
  dynamics_weight: 30.0
  synthetic_fraction: 0.5
  from_observation: frozen
evaluation:
  gnp_samples: 512
