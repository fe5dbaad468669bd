# boxes_cpu_elbo with dynamics supervision, the library's default: the ELBO plus
# 30 x -log q(theta_true | D) per training object (train.dynamics_weight), on the same dataset;
# its own MLflow experiment.
extends: ../../base/boxes_cpu.yaml
name: boxes_cpu_dynamics
train:
  dynamics_weight: 30.0
