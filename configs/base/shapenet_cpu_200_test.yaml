# base/shapenet_cpu.yaml with 50 held-out test geometries x 4 = 200 test objects instead of 100.
# Objects are keyed by geometry and dynamics index, so the training objects and the first 100 test
# objects are shapenet_cpu's; only the 10,000-particle filter is run. The data and evaluation of
# ablations/shapenet/shapenet_cpu_200_test*.yaml and shapenet_cpu_pool_*.yaml. A fragment: no
# name, only extended.
extends: shapenet_cpu.yaml
families:
  - name: shapenet_style
    train_geometries: 150
    test_geometries: 50
    dynamics_per_geometry: 4
evaluation:
  particle_counts: [10000]
