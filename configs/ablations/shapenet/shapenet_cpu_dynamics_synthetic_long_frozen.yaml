# shapenet_cpu_dynamics_synthetic_long whose GNP keeps the trained observation model's embedder and
# decoder (its latent read as the standardised dynamics) and trains its encoder alone: on the
# training objects themselves the 60-epoch GNP's own decoder trailed its filter by 0.07-0.09 AP
# at 5-10 grasps, while its encoder's posterior read through the observation model trailed by
# 0.02-0.04.
extends: ../../base/shapenet_cpu.yaml
name: shapenet_cpu_dynamics_synthetic_long_frozen
train:
  epochs: 60
  dynamics_weight: 30.0
  synthetic_fraction: 0.5
  from_observation: frozen
evaluation:
  particle_counts: [10000]
