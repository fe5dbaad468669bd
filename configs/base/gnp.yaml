# gnp's recommended GNP, which boxes_cpu.yaml and shapenet_cpu.yaml extend (why each setting:
# docs/results.md, "Median AP of the user configs"): the encoder trained alone on the observation
# model's embedder and decoder, its latent read as the standardised dynamics, with dynamics
# supervision and half of each batch synthetic objects labelled by the observation model; 512
# latent draws per prediction. The library's defaults stay the paper's GNP (docs/design.md §5).
# A fragment: no name, only extended.
train:
  dynamics_weight: 30.0
  synthetic_fraction: 0.5
  from_observation: frozen
evaluation:
  gnp_samples: 512
