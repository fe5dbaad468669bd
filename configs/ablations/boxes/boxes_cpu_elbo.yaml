# Boxes sized for a laptop CPU (base/boxes_cpu.yaml) with the GNP trained by the paper's plain
# ELBO; boxes_cpu_dynamics.yaml trains the library's default objective, configs/boxes_cpu.yaml
# gnp's recommended GNP, on the same data. Its sweep has SIS and IBIS at 10 to 10,000 particles
# (Fig. 5).
extends: ../../base/boxes_cpu.yaml
name: boxes_cpu_elbo
train:
  dynamics_weight: 0.0  # the paper's plain ELBO; boxes_cpu_dynamics.yaml is gnp's default
