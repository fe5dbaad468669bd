# shapenet_cpu_dynamics_synthetic with every training object synthetic (train.synthetic_fraction
# 1): the GNP learns only from the particle filter's prior and observation model, the pure
# amortization of the filter's posterior. Same dataset and observation model.
extends: shapenet_cpu_dynamics_synthetic.yaml
name: shapenet_cpu_dynamics_synthetic_only
train:
  synthetic_fraction: 1.0
