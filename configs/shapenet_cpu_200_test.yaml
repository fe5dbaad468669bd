# shapenet_cpu with 50 held-out test geometries x 4 = 200 test objects instead of 100, to tell
# whether its GNP's gaps to the 10,000-particle filter at 6 and 8 grasps (-0.034, -0.067 on 95
# scored objects, both 95 % intervals containing 0) are real. Objects are keyed by geometry and
# dynamics index, so the training objects and the first 100 test objects are shapenet_cpu's; only
# the 10,000-particle filter is run, the one the parity target names. Measured: the gap is real,
# about -0.03 paired from 5 grasps (README, "Results on shapenet_cpu").
extends: shapenet_cpu.yaml
name: shapenet_cpu_200_test
families:
  - name: shapenet_style
    train_geometries: 150
    test_geometries: 50
    dynamics_per_geometry: 4
evaluation:
  particle_counts: [10000]
  gnp_importance_samples: 0  # the one-pass posterior it was measured with (shapenet_cpu now weights)
  gnp_information_gain: encoder  # and information gain from the encoder's Gaussians
