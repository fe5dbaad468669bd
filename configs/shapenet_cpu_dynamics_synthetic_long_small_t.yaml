# shapenet_cpu_dynamics_synthetic_long with small partial contexts (t drawn from 0..10, as
# boxes_cpu_dynamics_small_t), so that the dynamics term weighs the first grasps more.
extends: shapenet_cpu_dynamics_synthetic_long.yaml
name: shapenet_cpu_dynamics_synthetic_long_small_t
train:
  partial_context: [0, 10]
