# The smoke experiment (same dataset content and hash) scaled out: generation chunks and sweep
# points on a Dask cluster, each model trained on 2 devices. `gnp pipeline
# configs/cluster_example.yaml` runs as is on one machine: a Dask LocalCluster of `workers`
# processes is started for each flow and the two training ranks run on the CPU. The runner and
# train.devices/strategy never change a hash.
name: cluster_example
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
  kind: dask                       # or: process (a local pool, the default)
  workers: 2                       # processes of the LocalCluster (one thread each)
  # address: tcp://127.0.0.1:8786  # use a running scheduler instead (`dask scheduler`)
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
  accelerator: cpu                 # gpu/cuda with devices: N trains on N GPUs
  devices: 2                       # ranks, launched in a subprocess; one MLflow run per model
  strategy: ddp
  threads: 1                       # torch threads per rank
