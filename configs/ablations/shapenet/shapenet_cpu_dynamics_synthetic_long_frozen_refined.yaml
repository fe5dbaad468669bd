# shapenet_cpu_dynamics_synthetic_long_frozen_512 (same GNP, 512 latent draws per prediction) with
# its posterior refined after every grasp by 20 Adam steps on the ELBO of the grasps so far
# (gnp.inference.refine): on the frozen GNP's random grasps this removed most of its gap to a
# 1,000-particle filter replaying them.
extends: ../../base/shapenet_cpu.yaml
name: shapenet_cpu_dynamics_synthetic_long_frozen_refined
train:
  epochs: 60
  dynamics_weight: 30.0
  synthetic_fraction: 0.5
  from_observation: frozen
evaluation:
  gnp_samples: 512
  gnp_refine_steps: 20
  particle_counts: [10000]
