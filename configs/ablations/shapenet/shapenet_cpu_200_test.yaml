# shapenet_cpu's GNP (then the recommended one: the one-pass posterior, information gain from the
# encoder's Gaussians; shapenet_cpu now weights) with 50 held-out test geometries x 4 = 200 test
# objects instead of 100 (base/shapenet_cpu_200_test.yaml), to tell whether its gaps to the
# 10,000-particle filter at 6 and 8 grasps (-0.034, -0.067 on 95 scored objects, both 95 %
# intervals containing 0) are real. The training objects and the first 100 test objects are
# shapenet_cpu's; only the 10,000-particle filter is run, the one the parity target names.
# Measured: the gap is real, about -0.03 paired from 5 grasps (docs/research-log.md, "Results on shapenet_cpu").
extends: ../../base/shapenet_cpu_200_test.yaml
name: shapenet_cpu_200_test
train:
  epochs: 60
  dynamics_weight: 30.0
  synthetic_fraction: 0.5
  from_observation: frozen
evaluation:
  gnp_samples: 512
