# Boxes sized for a laptop CPU (base/boxes_cpu.yaml), with gnp's recommended GNP (README "Results
# on boxes_cpu"; ablations/boxes/boxes_cpu_elbo.yaml trains the paper's plain ELBO on the same
# data). The GNP keeps the trained observation model's embedder and decoder, its latent read as
# the standardised dynamics, and trains its encoder alone (train.from_observation: frozen) with
# dynamics supervision, half of each batch synthetic objects labelled by the observation model,
# and partial contexts of 0-10 grasps; it is scored with 512 latent draws per prediction. Each of
# those measured better than the paper's ELBO and than gnp's library defaults on Boxes and
# ShapeNet-style objects. The filters are IBIS only (SIS is boxes_cpu_elbo's Fig. 5).
extends: base/boxes_cpu.yaml
name: boxes_cpu
train:
  dynamics_weight: 30.0
  synthetic_fraction: 0.5
  from_observation: frozen
  partial_context: [0, 10]
evaluation:
  gnp_samples: 512
  pf_algorithms: [ibis]
