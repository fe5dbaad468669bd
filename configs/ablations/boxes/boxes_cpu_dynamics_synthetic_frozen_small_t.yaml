# boxes_cpu_dynamics_synthetic_frozen_512 with the loss's partial context drawn from 0-10 grasps
# instead of 0..T: its encoder, trained with contexts of 0..40 grasps, lowered the AP after one
# grasp (0.777 -> 0.732) while the filter gained. Same dataset and observation model.
extends: ../../base/boxes_cpu.yaml
name: boxes_cpu_dynamics_synthetic_frozen_small_t
train:
  dynamics_weight: 30.0
  synthetic_fraction: 0.5
  from_observation: frozen
  partial_context: [0, 10]
evaluation:
  gnp_samples: 512
  particle_counts: [10000]
  pf_algorithms: [ibis]
