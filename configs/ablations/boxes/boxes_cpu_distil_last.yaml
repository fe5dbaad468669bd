# boxes_cpu_distil with its last epoch's weights (train.checkpoint: last) after 60 epochs. The
# distilled encoder's validation BCE stopped improving at epoch 24 of boxes_cpu_distil's 40 while
# its distillation loss kept falling (4.71 -> 4.67 nats per prefix), and that run evaluated and
# registered epoch 24: the BCE-best checkpoint is not the best posterior fit. The same sections as
# boxes_cpu_distil.yaml (tests/test_configs.py checks that the two differ only in name,
# train.epochs and train.checkpoint).
extends: ../../boxes_cpu.yaml
name: boxes_cpu_distil_last
model:
  encoder_pool: max_mean
  encoder_head_widths: [128, 128]
train:
  objective: posterior
  synthetic_fraction: 0.0
  histories_per_epoch: 16384
  history_batch_size: 64
  history_grasps: 25
  distil_weight: 1.0
  distil_particles: 1000
  distil_histories: 8
  epochs: 60
  patience: null
  checkpoint: last
evaluation:
  gnp_information_gain: linearised
  front_importance_samples: [32, 128, 512, 2048]
  pf_algorithms: [ibis, sis]
