# boxes_cpu_dynamics with θ unstandardised in the dynamics NLL (gnp's default before
# train.dynamics_standardise), on the same dataset; its own MLflow experiment.
extends: boxes_cpu_dynamics.yaml
name: boxes_cpu_dynamics_raw
train:
  dynamics_standardise: false
