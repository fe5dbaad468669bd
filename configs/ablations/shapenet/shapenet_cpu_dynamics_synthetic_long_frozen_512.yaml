# shapenet_cpu_dynamics_synthetic_long_frozen (same GNP) scored with 512 latent draws per
# prediction instead of 32: at 32, redrawing them moved the median AP by up to 0.035.
extends: ../../base/shapenet_cpu.yaml
name: shapenet_cpu_dynamics_synthetic_long_frozen_512
train:
  epochs: 60
  dynamics_weight: 30.0
  synthetic_fraction: 0.5
  from_observation: frozen
evaluation:
  gnp_samples: 512
  particle_counts: [10000]
