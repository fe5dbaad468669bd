# boxes_cpu_dynamics_synthetic whose GNP keeps the trained observation model's embedder and
# decoder (train.from_observation: frozen) and trains its encoder alone, scored with 512 latent
# draws per prediction: the variant that kept up with its filter on ShapeNet-style objects,
# measured on Boxes. Same dataset and observation model.
extends: ../../base/boxes_cpu.yaml
name: boxes_cpu_dynamics_synthetic_frozen_512
train:
  dynamics_weight: 30.0
  synthetic_fraction: 0.5
  from_observation: frozen
evaluation:
  gnp_samples: 512
  particle_counts: [10000]
  pf_algorithms: [ibis]
