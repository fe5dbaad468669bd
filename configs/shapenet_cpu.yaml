# ShapeNet-style objects sized for a laptop CPU (base/shapenet_cpu.yaml), with gnp's recommended
# GNP (as boxes_cpu.yaml; ablations/shapenet/shapenet_cpu_elbo.yaml trains the paper's plain ELBO
# on the same data): the encoder alone on the observation model's embedder and decoder, dynamics
# supervision, half synthetic objects, 60 epochs for both models (at 30 the validation BCE was
# still falling), 512 latent draws per prediction without the weights below. Partial contexts of
# 0-10 grasps, which brought the Boxes GNP nearer its filter, took this one further from it
# (README, "Results on shapenet_cpu"). Its belief is the importance-weighted posterior (2,048
# draws from q weighted by the decoder's likelihood, design §6): the one-pass posterior trailed
# the 10,000-particle filter by up to 0.07; the weights meet it.
# Information gain scores those weighted draws (design §7): with the encoder's Gaussians instead it
# trailed random after 2 grasps.
extends: base/shapenet_cpu.yaml
name: shapenet_cpu
train:
  epochs: 60
  dynamics_weight: 30.0
  synthetic_fraction: 0.5
  from_observation: frozen
evaluation:
  gnp_samples: 512
  gnp_importance_samples: 2048
  gnp_information_gain: weighted
