# Sizes shared by the laptop-CPU configs of both families (base/boxes_cpu.yaml,
# base/shapenet_cpu.yaml): the paper's 50 labelled grasps per object (+10 validation) and 200
# evaluation grasps, a candidate pool of 200 (the paper: 500), local clouds of 64 points (the
# authors' code: 256) and narrower point-cloud encoders, 30 epochs, the 25 adaptation grasps of
# the paper scored at 12 of their steps, particle filters replaying the GNP's grasps. A fragment:
# no name and no families, only extended.
seed: 0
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
  pf_sources: [replay]
model:
  global_widths: [64, 128, 256]
  local_widths: [32, 64, 128]
train:
  epochs: 30
  batch_size: 16
  patience: 8
