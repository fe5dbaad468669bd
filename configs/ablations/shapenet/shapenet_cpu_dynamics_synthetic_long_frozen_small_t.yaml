# shapenet_cpu_dynamics_synthetic_long_frozen_512 with the loss's partial context drawn from 0-10
# grasps instead of 0..T, as boxes_cpu_dynamics_synthetic_frozen_small_t: on Boxes that removed the
# frozen encoder's one-grasp dip and brought its medians within 0.009 of its filter from 5 grasps.
extends: ../../base/shapenet_cpu.yaml
name: shapenet_cpu_dynamics_synthetic_long_frozen_small_t
train:
  epochs: 60
  dynamics_weight: 30.0
  synthetic_fraction: 0.5
  from_observation: frozen
  partial_context: [0, 10]
evaluation:
  gnp_samples: 512
  particle_counts: [10000]
