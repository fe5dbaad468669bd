# boxes_cpu_dynamics with the partial context D_t of the loss drawn from 0-10 grasps instead of
# 0..T (T = 40 here): the small contexts, where the GNP trailed the particle filter most, weigh
# more. Same dataset and observation model; its sweep compares with IBIS at 10,000 particles only.
extends: ../../base/boxes_cpu.yaml
name: boxes_cpu_dynamics_small_t
train:
  dynamics_weight: 30.0
  partial_context: [0, 10]
evaluation:
  particle_counts: [10000]
  pf_algorithms: [ibis]
