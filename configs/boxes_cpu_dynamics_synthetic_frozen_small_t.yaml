# boxes_cpu_dynamics_synthetic_frozen_512 with the loss's partial context drawn from 0-10 grasps
# instead of 0..T: its encoder, trained with contexts of 0..40 grasps, lowered the AP after one
# grasp (0.777 -> 0.732) while the filter gained. Same dataset and observation model.
extends: boxes_cpu_dynamics_synthetic_frozen_512.yaml
name: boxes_cpu_dynamics_synthetic_frozen_small_t
train:
  partial_context: [0, 10]
