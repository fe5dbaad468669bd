# boxes_cpu_posterior on a second dataset: seed 1 (new geometries, dynamics and grasps) and a
# third of the training geometries (83 × 4 objects), the same 50 × 4 test objects' sizes.
extends: boxes_cpu_posterior.yaml
name: boxes_cpu_posterior_seed1
seed: 1
families:
  - name: boxes
    train_geometries: 83
    test_geometries: 50
    dynamics_per_geometry: 4
