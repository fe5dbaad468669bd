# shapenet_cpu_distil_box on a second dataset: seed 1 (new geometries, dynamics and grasps) and a
# third of the training geometries (50 × 4 objects), the same 25 × 4 test objects' sizes; the
# same sections as shapenet_cpu_distil_box.yaml (tests/test_configs.py checks that the two differ
# only in name, seed and families).
extends: ../../shapenet_cpu.yaml
name: shapenet_cpu_distil_box_seed1
seed: 1
families:
  - name: shapenet_style
    train_geometries: 50
    test_geometries: 25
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
  gnp_importance_samples: 0
  gnp_information_gain: linearised
  front_importance_samples: [32, 128, 512, 2048]
  particle_counts: [10, 100, 1000, 10000]
  pf_algorithms: [ibis, sis]
