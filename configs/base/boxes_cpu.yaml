# Boxes sized for a laptop CPU (about 1.5 h end to end on 2 idle cores, estimated from its stages):
# 250 training geometries x 4 dynamics samples (the paper: 1000 x 5) and 50 held-out test
# geometries x 4 = 200 test objects, with base/cpu.yaml's grasps, features and training length.
# Boxes are sized like the robot blocks of Fig. 10 (family defaults: a 4-7 cm cross-section, a
# 5-16 cm long side). The sweep compares the GNP with SIS and IBIS at 10 to 10,000 particles. The
# data and evaluation of boxes_cpu.yaml and of every ablations/boxes/ config but the seed-1 and
# mini ones.
# A fragment: no name, only extended.
extends: cpu.yaml
families:
  - name: boxes
    train_geometries: 250
    test_geometries: 50
    dynamics_per_geometry: 4
evaluation:
  particle_counts: [10, 100, 1000, 10000]
