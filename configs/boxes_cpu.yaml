# Boxes sized for a laptop CPU: 275 geometries (250 train, 25 held-out test) x 2 dynamics samples.
# Training objects get the paper's 50 labelled grasps (+10 validation); test objects the paper's
# 200 evaluation grasps and a candidate pool of 200 (the paper: 500) for adaptation.
name: boxes_cpu
seed: 0
families:
  - name: boxes
    train_geometries: 250
    test_geometries: 25
    dynamics_per_geometry: 2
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
  steps: [0, 1, 2, 5, 10, 15, 20, 25]
  max_objects: 30
  particle_counts: [10, 100, 1000, 10000]
  pf_sources: [replay]
model:
  global_widths: [64, 128, 256]
  local_widths: [32, 64, 128]
train:
  epochs: 30
  batch_size: 16
  patience: 8
