# ShapeNet-style procedural objects at the paper's scale (§IV-A); the 12 shape kinds cycle
# over geometry indices. Features, widths and training as configs/boxes.yaml.
name: shapenet_style
seed: 0
families:
  - name: shapenet_style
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
