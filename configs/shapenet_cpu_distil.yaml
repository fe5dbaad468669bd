# shapenet_cpu_posterior's posterior-estimator GNP with the particle filter distilled into it on
# real histories (train.distil_weight, docs/design.md §5): before training, IBIS@1,000 runs over
# 4 random orderings of 25 of each training object's labelled grasps, and every batch adds the
# cross-entropy of q from its posterior at each prefix to the synthetic histories' NLL. On the
# simulator's labels the plain posterior estimator trailed the filter by 0.02-0.03 (the
# observation model is misspecified there; docs/results.md). Information gain is the linearised
# one (design §7: the decoder's logit linearised in z at q's mean, one decoder pass at one latent).
extends: shapenet_cpu_posterior.yaml
name: shapenet_cpu_distil
train:
  distil_weight: 1.0
  distil_particles: 1000
  distil_histories: 4
evaluation:
  gnp_information_gain: linearised
