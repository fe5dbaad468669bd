# shapenet_cpu_dynamics_synthetic_long_frozen with every training object synthetic: the encoder
# alone trains, on the particle filter's own prior and observation model, so that q(θ | D)
# amortizes exactly the posterior the filter computes.
extends: ../../base/shapenet_cpu.yaml
name: shapenet_cpu_dynamics_synthetic_only_frozen
train:
  epochs: 60
  dynamics_weight: 30.0
  synthetic_fraction: 1.0
  from_observation: frozen
evaluation:
  particle_counts: [10000]
