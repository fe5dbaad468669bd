# shapenet_cpu_elbo with dynamics supervision (train.dynamics_weight, as in boxes_cpu_dynamics), on
# the same dataset; its own MLflow experiment.
extends: ../../base/shapenet_cpu.yaml
name: shapenet_cpu_dynamics
train:
  dynamics_weight: 30.0
