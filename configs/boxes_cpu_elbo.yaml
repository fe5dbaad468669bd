# Boxes sized for a laptop CPU (about 1.5 h end to end on 2 idle cores, estimated from its stages):
# 250 training geometries x 4 dynamics samples (the paper: 1000 x 5) with the paper's 50 labelled
# grasps (+10 validation); 50 held-out test geometries x 4 = 200 test objects with the paper's 200
# evaluation grasps and a candidate pool of 200 (the paper: 500). Boxes are sized like the robot
# blocks of Fig. 10 (family defaults: a 4-7 cm cross-section, a 5-16 cm long side). The GNP is
# trained with the paper's plain ELBO; boxes_cpu_dynamics.yaml trains the library's default
# objective, boxes_cpu.yaml gnp's recommended GNP, on the same data.
name: boxes_cpu_elbo
seed: 0
families:
  - name: boxes
    train_geometries: 250
    test_geometries: 50
    dynamics_per_geometry: 4
grasps:
  train_per_object: 50
  val_per_object: 10
  eval_per_object: 200
  pool_per_object: 200
features:
  global_points: 256
  local_points: 64
runner:
  workers: 2
objects_per_chunk: 10
evaluation:
  n_steps: 25
  steps: [0, 1, 2, 3, 4, 5, 6, 8, 10, 15, 20, 25]
  particle_counts: [10, 100, 1000, 10000]
  pf_sources: [replay]
model:
  global_widths: [64, 128, 256]
  local_widths: [32, 64, 128]
train:
  epochs: 30
  batch_size: 16
  patience: 8
  dynamics_weight: 0.0  # the paper's plain ELBO; boxes_cpu_dynamics.yaml is gnp's default
