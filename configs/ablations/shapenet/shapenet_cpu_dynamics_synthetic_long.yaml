# shapenet_cpu_dynamics_synthetic trained twice as long (60 epochs, observation model and GNP):
# at 30 epochs the validation BCE of every shapenet_cpu training was still falling.
extends: ../../base/shapenet_cpu.yaml
name: shapenet_cpu_dynamics_synthetic_long
train:
  epochs: 60
  dynamics_weight: 30.0
  synthetic_fraction: 0.5
evaluation:
  particle_counts: [10000]
