# shapenet_cpu_dynamics_synthetic_long with small partial contexts (t drawn from 0..10, as
# boxes_cpu_dynamics_small_t), so that the dynamics term weighs the first grasps more.
extends: ../../base/shapenet_cpu.yaml
name: shapenet_cpu_dynamics_synthetic_long_small_t
train:
  epochs: 60
  dynamics_weight: 30.0
  synthetic_fraction: 0.5
  partial_context: [0, 10]
evaluation:
  particle_counts: [10000]
