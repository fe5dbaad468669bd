# Boxes sized for a laptop CPU (base/boxes_cpu.yaml) with gnp's recommended GNP (base/gnp.yaml)
# and partial contexts of 0-10 grasps, against IBIS (docs/results.md, "configs/boxes_cpu.yaml").
extends: [base/boxes_cpu.yaml, base/gnp.yaml]
name: boxes_cpu
train:
  partial_context: [0, 10]
evaluation:
  pf_algorithms: [ibis]
