# shapenet_cpu_dynamics_synthetic_long_frozen_512 (same GNP, 512 latent draws per prediction) with
# its posterior refined after every grasp by 20 Adam steps on the ELBO of the grasps so far
# (gnp.inference.refine): on the frozen GNP's random grasps this removed most of its gap to a
# 1,000-particle filter replaying them.
extends: shapenet_cpu_dynamics_synthetic_long_frozen_512.yaml
name: shapenet_cpu_dynamics_synthetic_long_frozen_refined
evaluation:
  gnp_refine_steps: 20
