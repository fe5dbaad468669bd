# boxes_cpu_dynamics with θ unstandardised in the dynamics NLL (gnp's default before
# train.dynamics_standardise), on the same dataset; its own MLflow experiment.
extends: ../../base/boxes_cpu.yaml
name: boxes_cpu_dynamics_raw
train:
  dynamics_weight: 30.0
  dynamics_standardise: false
