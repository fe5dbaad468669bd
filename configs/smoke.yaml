# Tiny end-to-end config: both families, a handful of objects, few grasps. For tests and the
# README's first command; runs in a couple of minutes on a laptop CPU.
name: smoke
seed: 0
families:
  - name: boxes
    train_geometries: 4
    test_geometries: 2
    dynamics_per_geometry: 2
  - name: shapenet_style
    train_geometries: 4
    test_geometries: 2
    dynamics_per_geometry: 2
grasps:
  train_per_object: 10
  val_per_object: 4
  eval_per_object: 10
  pool_per_object: 10
features:
  global_points: 64
  local_points: 16
runner:
  workers: 2
evaluation:
  n_steps: 5
  steps: [0, 1, 2, 5]
  pool_size: 5
  particle_counts: [10, 100]
  pf_sources: [replay]
model:
  global_widths: [32, 64]
  local_widths: [32, 64]
  encoder_widths: [64, 64]
  decoder_widths: [64, 32]
train:
  epochs: 3
  batch_size: 4
  targets: 4
