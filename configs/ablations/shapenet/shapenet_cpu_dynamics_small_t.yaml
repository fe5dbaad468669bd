# shapenet_cpu_dynamics with the partial context D_t of the loss drawn from 0-10 grasps instead of
# 0..T (as boxes_cpu_dynamics_small_t), on the same dataset; its own MLflow experiment.
extends: ../../base/shapenet_cpu.yaml
name: shapenet_cpu_dynamics_small_t
train:
  dynamics_weight: 30.0
  partial_context: [0, 10]
