# ShapeNet-style objects sized for a laptop CPU: 150 training geometries x 4 dynamics samples (the
# 12 shape kinds cycle over geometry indices) and 25 held-out test geometries x 4 = 100 test
# objects, with base/cpu.yaml's grasps, features and training length. The sweep compares the GNP
# with IBIS at 1,000 and 10,000 particles only (SIS and the small filters are boxes_cpu_elbo's
# Fig. 5), without the robot-block demo. The data and evaluation of shapenet_cpu.yaml and of the
# ablations/shapenet/ configs with 100 test objects. A fragment: no name, only extended.
extends: cpu.yaml
families:
  - name: shapenet_style
    train_geometries: 150
    test_geometries: 25
    dynamics_per_geometry: 4
evaluation:
  demo: false
  particle_counts: [1000, 10000]
  pf_algorithms: [ibis]
