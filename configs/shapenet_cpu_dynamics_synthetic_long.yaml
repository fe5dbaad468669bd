# shapenet_cpu_dynamics_synthetic trained twice as long (60 epochs, observation model and GNP):
# at 30 epochs the validation BCE of every shapenet_cpu training was still falling.
extends: shapenet_cpu_dynamics_synthetic.yaml
name: shapenet_cpu_dynamics_synthetic_long
train:
  epochs: 60
