# shapenet_cpu_dynamics_synthetic_long_frozen (same GNP) scored with 512 latent draws per
# prediction instead of 32: at 32, redrawing them moved the median AP by up to 0.035.
extends: shapenet_cpu_dynamics_synthetic_long_frozen.yaml
name: shapenet_cpu_dynamics_synthetic_long_frozen_512
evaluation:
  gnp_samples: 512
