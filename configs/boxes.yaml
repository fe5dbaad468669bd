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
evaluation:
  # The sweep scores the first 200 of the 500 test objects against IBIS with 1,000 particles: on
  # two cores a 10,000-particle filter takes more than half an hour per 200 objects. Remove these
  # lines for the paper's full sweep (500 objects, SIS and IBIS, 10 to 10,000 particles).
  max_objects: 200
  steps: [0, 1, 2, 3, 4, 5, 6, 8, 10, 15, 20, 25]
  particle_counts: [1000]
  pf_algorithms: [ibis]
  pf_sources: [replay]
train:
  epochs: 20
  batch_size: 16
  patience: 8
runner:
  workers: 2
