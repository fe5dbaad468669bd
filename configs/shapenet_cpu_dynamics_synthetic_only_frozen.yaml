# shapenet_cpu_dynamics_synthetic_long_frozen with every training object synthetic: the encoder
# alone trains, on the particle filter's own prior and observation model, so that q(θ | D)
# amortizes exactly the posterior the filter computes.
extends: shapenet_cpu_dynamics_synthetic_long_frozen.yaml
name: shapenet_cpu_dynamics_synthetic_only_frozen
train:
  synthetic_fraction: 1.0
