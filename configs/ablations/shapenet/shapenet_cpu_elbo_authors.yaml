# shapenet_cpu_elbo (the paper's plain ELBO) with the authors' two training options: their KL
# schedule (0.01 up to epoch 10, then +0.1 an epoch, 1 from epoch 20) and a random rotation of every
# training object in every batch. The axis of their rotation is not in what we have of their code;
# about the vertical is the conservative choice (gnp's labels would allow any rotation).
extends: ../../base/shapenet_cpu.yaml
name: shapenet_cpu_elbo_authors
train:
  dynamics_weight: 0.0
  kl_ramp: {}
  rotation: z
