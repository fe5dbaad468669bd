# boxes_cpu_posterior's posterior-estimator GNP with the particle filter distilled into it, as
# ../shapenet/shapenet_cpu_distil.yaml: IBIS@1,000 on 8 random orderings of 25 of each training
# object's labelled grasps, the cross-entropy of q from its posterior at every prefix added to the
# synthetic histories' NLL, 40 epochs without early stopping, linearised information gain.
extends: ../../boxes_cpu.yaml
name: boxes_cpu_distil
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
  epochs: 40
  patience: null
evaluation:
  gnp_information_gain: linearised
  front_importance_samples: [32, 128, 512, 2048]
  pf_algorithms: [ibis, sis]
