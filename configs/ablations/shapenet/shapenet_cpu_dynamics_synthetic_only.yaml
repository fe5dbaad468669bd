# shapenet_cpu_dynamics_synthetic with every training object synthetic (train.synthetic_fraction
# 1): the GNP learns only from the particle filter's prior and observation model, the pure
# amortization of the filter's posterior. Same dataset and observation model.
extends: ../../base/shapenet_cpu.yaml
name: shapenet_cpu_dynamics_synthetic_only
train:
  dynamics_weight: 30.0
  synthetic_fraction: 1.0
evaluation:
  particle_counts: [10000]
