"""Physics of the grasp labeller, the antipodal sampler and determinism of labels."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from gnp.config import Config, GraspConfig, LabelConfig
from concurrent.futures import ProcessPoolExecutor

from gnp.data.chunks import label_chunk, make_chunks
from gnp.data.objects import STREAM_DYNAMICS, STREAM_GRASPS, ObjectSpec, geometry_for, object_specs
from gnp.objects import Dynamics, make_box, sample_dynamics
from gnp.sim.grasps import GraspError, Grasps, sample_antipodal, sample_grasps
from gnp.objects.geometry import Geometry
from gnp.sim.labeller import START_GAP, Labeller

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


BLOCK = make_box("block-a", np.array([0.06, 0.14, 0.055]))
"""Fig. 10's first robot block; grasps close across its 6 cm side (x) at y along the 14 cm side."""


def lever_grasps(com_y: float, levers: list[float], forces: list[float]) -> tuple[Grasps, np.ndarray]:
    """Grasps whose midpoint sits `lever` from the CoM along the long side, on both sides of it,
    at five heights and from above and below: 20 grasps per (lever, force)."""
    rows = [(com_y + side * lever, z, up, f, lever) for lever in levers for f in forces
            for side in (-1, 1) for z in (-0.01, -0.005, 0.0, 0.005, 0.01) for up in (-1.0, 1.0)]
    y, z, up, force, lever = (np.array(c) for c in zip(*rows, strict=True))
    n = len(rows)
    grasps = Grasps(p1=np.stack([np.full(n, -0.03), y, z], axis=1),
                    p2=np.stack([np.full(n, 0.03), y, z], axis=1),
                    n1=np.tile([-1.0, 0.0, 0.0], (n, 1)), n2=np.tile([1.0, 0.0, 0.0], (n, 1)),
                    approach=np.stack([np.zeros(n), np.zeros(n), up], axis=1), force=force)
    return grasps, lever


def test_stable_fraction_rises_with_force_at_a_fixed_lever_arm():
    """On a long block the CoM's lever arm about the grasp sets the torsion the pads must hold
    (m·a·r against about 2·μ·F·r_pad), so at a fixed lever arm more force holds more often, and
    at a fixed force a longer lever arm holds less often. About 300 labels."""
    levers, forces = [0.015, 0.035], [5.0, 10.0, 15.0, 20.0]
    com_y = 0.02
    grasps, lever = lever_grasps(com_y, levers, forces)
    for friction in (0.2, 0.3):
        with Labeller(LabelConfig()) as lab:
            lab.load(BLOCK, Dynamics(0.236, friction, np.array([0.0, com_y, 0.0])))
            free = ~lab.collides(grasps)
            y, outcomes = lab.label(grasps[free])
        force, arm = grasps.force[free], lever[free]
        table = np.array([[y[(arm == r) & (force == f)].mean() for f in forces] for r in levers])
        assert (np.diff(table, axis=1) >= 0).all() and (table[:, -1] > table[:, 0]).all(), table
        assert (table[1] <= table[0]).all() and table[1].sum() < table[0].sum(), table
        rotation_only = [o for o in outcomes if not o.stable and o.rotation_deg > 10
                         and o.translation < 0.02]
        assert rotation_only, "off-CoM grasps fail by turning about the closing axis"


def test_translation_only_criterion_passes_turning_grasps():
    """`criterion: translation` (the authors' labeller as run) never fails a grasp for turning:
    every grasp that holds under the default criterion holds under it, and some that turn more
    than 10° (but move under 2 cm) hold only under it."""
    grasps, _ = lever_grasps(0.02, [0.015, 0.035], [5.0, 10.0])
    dynamics = Dynamics(0.236, 0.3, np.array([0.0, 0.02, 0.0]))
    labels = {}
    for criterion in ("translation_rotation", "translation"):
        with Labeller(LabelConfig(criterion=criterion)) as lab:
            lab.load(BLOCK, dynamics)
            labels[criterion] = lab.label(grasps[~lab.collides(grasps)])[0]
    ours, as_run = labels["translation_rotation"], labels["translation"]
    assert (as_run[ours == 1] == 1).all()
    assert as_run.sum() > ours.sum(), (ours.mean(), as_run.mean())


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


def shapenet_object(labeller: Labeller, index: int, n: int) -> Grasps:
    """Load ShapeNet-style object `index` (train split, first dynamics) as the dataset makes it;
    returns n of its grasps. Its curved, multi-part shapes are where contact history showed."""
    cfg = Config.model_validate({"name": "t", "families": [
        {"name": "shapenet_style", "train_geometries": index + 1, "test_geometries": 0}]})
    spec = ObjectSpec("shapenet_style", "train", index, 0)
    geometry = geometry_for(cfg.family("shapenet_style"), spec.geometry_index, cfg.seed)
    labeller.load(geometry, sample_dynamics(geometry, spec.rng(cfg.seed, STREAM_DYNAMICS), cfg.dynamics))
    return sample_grasps(geometry, n, spec.rng(cfg.seed, STREAM_GRASPS), cfg.grasps,
                         labeller.collides)


def test_a_label_depends_only_on_its_object_and_grasp(labeller):
    """No contact history leaks from one grasp to the next: the same grasps, labelled again in
    reverse order after collision checks, give bit-identical outcomes."""
    grasps = shapenet_object(labeller, 14, 10)
    first = labeller.label(grasps)[1]
    labeller.collides(grasps)
    again = labeller.label(grasps[np.arange(len(grasps))[::-1]])[1]
    assert first == again[::-1]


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


def test_bench_sim_labels_pybullets_own_objects_in_both_modes():
    """`gnp bench sim` on the `meshes` family built from the objects inside the pybullet wheel:
    both modes label the same grasps; speeds and agreement are reported."""
    from gnp.bench import sim

    result = sim.run(n_grasps=6, families=("meshes",), per_object=3, workers=1, mesh_objects=3)
    meshes = result["families"]["meshes"]
    assert meshes["grasps"] == 6 and meshes["objects"] >= 2
    agreed = meshes["agreement"] * meshes["grasps"]
    assert abs(agreed - round(agreed)) < 1e-9 and agreed >= meshes["grasps"] / 2  # labels that agree
    assert meshes["labels_per_s_per_core_fast"] > meshes["labels_per_s_per_core_reference"] > 0
    assert 0 < meshes["steps_per_label_fast"] < meshes["steps_per_label_reference"]
    assert meshes["cpu_us_per_step_fast"] > 0


@pytest.fixture(scope="module")
def authors_labeller():
    with Labeller(LabelConfig(protocol="authors")) as lab:
        yield lab


def test_authors_protocol_holds_a_centred_strong_grasp_on_a_light_box(authors_labeller):
    authors_labeller.load(BOX, Dynamics(0.1, 0.3, np.zeros(3)))
    y, outcomes = authors_labeller.label(side_grasps([0.0], [20]))
    assert y[0] == 1 and outcomes[0].translation < 0.02


def test_authors_protocol_drops_a_weak_far_grasp_on_a_heavy_slippery_box(authors_labeller):
    authors_labeller.load(BOX, Dynamics(0.3, 0.1, np.array([0.0, 0.0, 0.05])))
    y, outcomes = authors_labeller.label(side_grasps([-0.05], [5]))
    assert y[0] == 0 and outcomes[0].translation > 0.02 and outcomes[0].failed_direction >= 0


def test_label_protocol_default_keeps_hashes_and_authors_changes_the_data_hash():
    assert tiny_config(protocol="gnp").data_hash() == tiny_config().data_hash()
    assert tiny_config(protocol="gnp").hash() == tiny_config().hash()
    assert tiny_config(protocol="authors").data_hash() != tiny_config().data_hash()


def test_label_protocol_rejects_unknown_values_and_gnp_only_fields():
    from pydantic import ValidationError

    with pytest.raises(ValidationError, match="protocol"):
        LabelConfig(protocol="paper")
    with pytest.raises(ValidationError, match="protocol: 'authors'.*hold_s"):
        LabelConfig(protocol="authors", hold_s=1.0)
    assert LabelConfig(protocol="authors", n_directions=20).protocol == "authors"


def test_fast_mode_starts_the_fingers_outside_collision_parts_that_bulge_past_the_mesh():
    """The width is measured on the mesh but Bullet collides the parts: a part 3 mm wider on each
    side than the 4 cm box it covers moves the start 3 mm out; exact parts keep it at 2 mm out of
    the contacts, and a part the grasp axis meets only beyond the open fingers does not count."""
    dynamics = Dynamics(0.2, 0.3, np.zeros(3))
    grasps = side_grasps([0.0, 0.03], [10.0, 10.0])
    bulging = Geometry("bulging", "boxes", BOX.mesh, (trimesh.creation.box(extents=[0.046, 0.04, 0.12]),))
    far_leg = trimesh.creation.box(extents=[0.02, 0.04, 0.12])
    far_leg.apply_translation([0.08, 0.0, 0.0])
    u_shape = Geometry("u", "boxes", BOX.mesh, (BOX.parts[0], far_leg))
    with Labeller(LabelConfig()) as lab:
        for geometry, start in ((BOX, 0.02 + START_GAP), (bulging, 0.023 + START_GAP), (u_shape, 0.02 + START_GAP)):
            lab.load(geometry, dynamics)
            assert [lab.start_opening(grasps, i) for i in range(2)] == pytest.approx([start] * 2), geometry.geometry_id
        lab.load(bulging, dynamics)
        assert lab.label(grasps)[0].tolist() == [1, 1], "a centred 10 N grasp of a light box holds"
