# ShapeNet-style objects sized for a laptop CPU: 150 training geometries x 4 dynamics samples
# (the 12 shape kinds cycle over geometry indices) with the paper's 50 labelled grasps (+10
# validation), 25 held-out test geometries x 4 = 100 test objects with 200 evaluation grasps and
# a candidate pool of 200. The same training as boxes_cpu_elbo (the paper's plain ELBO;
# shapenet_cpu_dynamics.yaml trains the library's default, shapenet_cpu.yaml the recommended
# GNP); the sweep compares the GNP with IBIS at 1,000 and 10,000 particles only (SIS and the
# small filters are boxes_cpu_elbo's Fig. 5), without the robot-block demo.
extends: boxes_cpu_elbo.yaml
name: shapenet_cpu_elbo
families:
  - name: shapenet_style
    train_geometries: 150
    test_geometries: 25
    dynamics_per_geometry: 4
evaluation:
  demo: false
  particle_counts: [1000, 10000]
  pf_algorithms: [ibis]
