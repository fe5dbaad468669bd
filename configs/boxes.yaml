# Boxes at the paper's scale (§IV-A): 1000 training geometries x 5 dynamics samples, 50 labelled
# grasps each; 100 held-out geometries x 5 for testing, each with 200 evaluation grasps and a
# pool of 500 candidates for adaptation. Local clouds of 64 points (the authors' code: 256) and the
# boxes_cpu model widths keep one training epoch of 5000 objects near 50 s on two cores.
name: boxes
seed: 0
families:
  - name: boxes
    train_geometries: 1000
    test_geometries: 100
    dynamics_per_geometry: 5
grasps:
  train_per_object: 50
  val_per_object: 10
  eval_per_object: 200
  pool_per_object: 500
features:
  global_points: 256
  local_points: 64
model:
  global_widths: [64, 128, 256]
  local_widths: [32, 64, 128]
train:
  epochs: 30
  batch_size: 16
  patience: 8
runner:
  workers: 2
