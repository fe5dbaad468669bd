"""Physics of the grasp labeller, the antipodal sampler and determinism of labels."""

from __future__ import annotations

import numpy as np
import pytest

from gnp.config import Config, GraspConfig, LabelConfig
from concurrent.futures import ProcessPoolExecutor

from gnp.data.chunks import label_chunk, make_chunks
from gnp.data.objects import object_specs
from gnp.objects import Dynamics, make_box
from gnp.sim.grasps import GraspError, Grasps, sample_antipodal, sample_grasps
from gnp.sim.labeller import Labeller

BOX = make_box("test-box", np.array([0.04, 0.04, 0.12]))
"""A 4 x 4 x 12 cm box; grasps close across x at height h along the long axis z."""


def side_grasps(heights: list[float], forces: list[float]) -> Grasps:
    n = len(heights)
    h = np.asarray(heights, dtype=float)
    return Grasps(
        p1=np.stack([np.full(n, -0.02), np.zeros(n), h], axis=1),
        p2=np.stack([np.full(n, 0.02), np.zeros(n), h], axis=1),
        n1=np.tile([-1.0, 0.0, 0.0], (n, 1)),
        n2=np.tile([1.0, 0.0, 0.0], (n, 1)),
        approach=np.tile([0.0, 1.0, 0.0], (n, 1)),
        force=np.asarray(forces, dtype=float),
    )


@pytest.fixture(scope="module")
def labeller():
    with Labeller(LabelConfig()) as lab:
        yield lab


def labels_for(labeller: Labeller, mass: float, friction: float, grasps: Grasps,
               com=(0.0, 0.0, 0.0)) -> np.ndarray:
    labeller.load(BOX, Dynamics(mass, friction, np.asarray(com)))
    assert not labeller.collides(grasps).any()
    return labeller.label(grasps)[0]


def assert_monotone(labels: np.ndarray, increasing: bool) -> None:
    steps = np.diff(labels.astype(int))
    assert (steps >= 0).all() if increasing else (steps <= 0).all(), labels
    assert labels.min() == 0 and labels.max() == 1, labels


def test_success_rises_with_force(labeller):
    y = labels_for(labeller, 0.3, 0.15, side_grasps([0.0] * 5, [5, 8, 12, 16, 20]))
    assert_monotone(y, increasing=True)


def test_success_rises_with_friction(labeller):
    y = [labels_for(labeller, 0.3, mu, side_grasps([0.0], [10]))[0] for mu in (0.1, 0.12, 0.2, 0.3)]
    assert_monotone(np.array(y), increasing=True)


def test_success_falls_with_mass(labeller):
    y = [labels_for(labeller, m, 0.1, side_grasps([0.0], [10]))[0] for m in (0.1, 0.15, 0.25, 0.3)]
    assert_monotone(np.array(y), increasing=False)


def test_success_falls_with_distance_to_com(labeller):
    heights = [0.0, 0.01, 0.02, 0.03, 0.04, 0.055]
    y = labels_for(labeller, 0.3, 0.2, side_grasps(heights, [15] * len(heights)))
    assert_monotone(y, increasing=False)


def test_centred_strong_grasp_on_light_box_holds(labeller):
    assert labels_for(labeller, 0.1, 0.3, side_grasps([0.0], [20]))[0] == 1


def test_weak_far_grasp_on_heavy_slippery_box_fails(labeller):
    y = labels_for(labeller, 0.3, 0.1, side_grasps([-0.05], [5]), com=(0.0, 0.0, 0.05))
    assert y[0] == 0


def test_rotation_threshold_fires(labeller):
    """An off-CoM grasp that pivots without sliding 2 cm fails on the 10 degree test."""
    labeller.load(BOX, Dynamics(0.3, 0.2, np.zeros(3)))
    _, outcomes = labeller.label(side_grasps([0.02], [10]))
    o = outcomes[0]
    assert not o.stable and o.rotation_deg > 10 and o.translation < 0.02


def test_fast_mode_matches_reference(labeller):
    grasps = side_grasps([0.0, 0.02, 0.04, 0.0], [6, 12, 18, 20])
    fast = labels_for(labeller, 0.2, 0.2, grasps)
    with Labeller(LabelConfig(mode="reference")) as ref:
        ref.load(BOX, Dynamics(0.2, 0.2, np.zeros(3)))
        assert (ref.label(grasps)[0] == fast).all()


def test_open_gripper_collision():
    """Approaching along the 12 cm axis puts the palm inside the box."""
    g = side_grasps([0.0], [10])
    into_box = Grasps(g.p1, g.p2, g.n1, g.n2, np.array([[0.0, 0.0, 1.0]]), g.force)
    with Labeller(LabelConfig()) as lab:
        lab.load(BOX, Dynamics(0.2, 0.2, np.zeros(3)))
        assert lab.collides(into_box).tolist() == [True]
        assert lab.collides(g).tolist() == [False]


def test_antipodal_sampler_respects_limits():
    cfg = GraspConfig()
    rng = np.random.default_rng(0)
    g = sample_antipodal(BOX, 200, rng, cfg)
    assert len(g) == 200
    assert ((g.width > cfg.min_width) & (g.width < cfg.max_width)).all()
    cos = np.einsum("ij,ij->i", g.n2, g.axis)
    assert (cos >= np.cos(np.deg2rad(cfg.antipodal_deg)) - 1e-9).all()
    assert np.allclose(np.einsum("ij,ij->i", g.approach, g.axis), 0, atol=1e-9)
    assert ((g.force >= 5) & (g.force <= 20)).all()


def test_too_wide_object_has_no_grasps():
    wide = make_box("wide", np.array([0.10, 0.10, 0.10]))
    with Labeller(LabelConfig()) as lab:
        lab.load(wide, Dynamics(0.2, 0.2, np.zeros(3)))
        with pytest.raises(GraspError, match="wide"):
            sample_grasps(wide, 5, np.random.default_rng(0), GraspConfig(), lab.collides)


def tiny_config(**label) -> Config:
    return Config.model_validate({
        "name": "tiny", "seed": 3,
        "families": [
            {"name": "boxes", "train_geometries": 2, "test_geometries": 0, "dynamics_per_geometry": 2},
            {"name": "shapenet_style", "train_geometries": 2, "test_geometries": 0,
             "dynamics_per_geometry": 1},
        ],
        "grasps": {"train_per_object": 4, "val_per_object": 0},
        "features": {"global_points": 16, "local_points": 8},
        "label": label,
    })


def test_same_seed_same_labels_across_runs_and_workers():
    cfg = tiny_config()
    specs = object_specs(cfg)
    one = [o for chunk in make_chunks(specs, 1) for o in label_chunk(cfg, chunk)[0]]
    chunks = make_chunks(specs, 2)
    with ProcessPoolExecutor(max_workers=2) as pool:
        two = [o for objs, _ in pool.map(label_chunk, [cfg] * len(chunks), chunks) for o in objs]
    again = label_chunk(cfg, make_chunks(specs, 100)[0])[0]
    for a, b, c in zip(one, two, again, strict=True):
        assert a.spec == b.spec == c.spec
        assert np.array_equal(a.labels, b.labels) and np.array_equal(a.labels, c.labels)
        assert np.array_equal(a.grasps.p1, b.grasps.p1)
        assert np.array_equal(a.local, c.local) and np.array_equal(a.cloud, b.cloud)
