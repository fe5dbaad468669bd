# boxes_cpu_dynamics with half of each training batch's objects synthetic
# (train.synthetic_fraction: the object's geometry and grasps, dynamics from the particle
# filter's prior, labels from the trained observation model), so that the encoder amortizes the
# filter's posterior with a fresh θ per geometry in every batch. Same dataset and observation
# model; its sweep compares with IBIS at 10,000 particles only.
extends: ../../base/boxes_cpu.yaml
name: boxes_cpu_dynamics_synthetic
train:
  dynamics_weight: 30.0
  synthetic_fraction: 0.5
evaluation:
  particle_counts: [10000]
  pf_algorithms: [ibis]
