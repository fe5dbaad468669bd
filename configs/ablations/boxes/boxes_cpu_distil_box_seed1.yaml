# boxes_cpu_distil_box on a second dataset: seed 1 and a third of the training geometries (83 × 4
# objects), the same 50 × 4 test objects' sizes; the same sections as boxes_cpu_distil_box.yaml
# (tests/test_configs.py checks that the two differ only in name, seed and families).
extends: ../../boxes_cpu.yaml
name: boxes_cpu_distil_box_seed1
seed: 1
families:
  - name: boxes
    train_geometries: 83
    test_geometries: 50
    dynamics_per_geometry: 4
model:
  encoder_pool: max_mean
  encoder_head_widths: [128, 128]
  encoder_covariance: full
  encoder_support: prior_box
train:
  objective: posterior
  synthetic_fraction: 0.0
  histories_per_epoch: 16384
  history_batch_size: 64
  history_grasps: 25
  distil_weight: 1.0
  distil_particles: 1000
  distil_histories: 8
  epochs: 120
  lr_schedule: cosine
  patience: null
  checkpoint: last
evaluation:
  gnp_information_gain: linearised
  front_importance_samples: [32, 128, 512, 2048]
  pf_algorithms: [ibis, sis]
