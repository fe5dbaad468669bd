# ShapeNet-style objects sized for a laptop CPU (base/shapenet_cpu.yaml) with gnp's recommended GNP
# (base/gnp.yaml), both models 60 epochs, predicting and choosing grasps by the importance-weighted
# posterior (2,048 draws of q weighted by the decoder; docs/results.md, "configs/shapenet_cpu.yaml").
extends: [base/shapenet_cpu.yaml, base/gnp.yaml]
name: shapenet_cpu
train:
  epochs: 60
evaluation:
  gnp_importance_samples: 2048
  gnp_information_gain: weighted
