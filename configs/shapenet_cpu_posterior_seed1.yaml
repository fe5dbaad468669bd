# shapenet_cpu_posterior on a second dataset: seed 1 (new geometries, dynamics and grasps) and a
# third of the training geometries (50 × 4 objects), the same 25 × 4 test objects' sizes.
extends: shapenet_cpu_posterior.yaml
name: shapenet_cpu_posterior_seed1
seed: 1
families:
  - name: shapenet_style
    train_geometries: 50
    test_geometries: 25
    dynamics_per_geometry: 4
