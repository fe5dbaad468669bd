# ShapeNet-style objects sized for a laptop CPU (base/shapenet_cpu.yaml) with the same training as
# boxes_cpu_elbo, the paper's plain ELBO; shapenet_cpu_dynamics.yaml trains the library's default
# objective, configs/shapenet_cpu.yaml the recommended GNP, on the same data.
extends: ../../base/shapenet_cpu.yaml
name: shapenet_cpu_elbo
train:
  dynamics_weight: 0.0  # the paper's plain ELBO
