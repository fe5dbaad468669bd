"""Bad input, fuzzed: every bad config or mesh file gets a clear error, and nothing is written.

Configs are mutations of `configs/smoke.yaml`; mesh folders hold generated bad files beside one
good box. Hypothesis runs derandomized (the same examples on every run), so failures reproduce.
"""

from __future__ import annotations

import copy
import math
import os
import struct
import tempfile
from pathlib import Path

import numpy as np
import pytest
import trimesh
import yaml
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from gnp.config import ALL_SHAPES, Config, ConfigError, load_config
from gnp.data.generate import check_inputs
from gnp.objects.geometry import check_geometry
from gnp.objects.loader import load_mesh_dir

FUZZ = settings(max_examples=40, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow])
SMOKE_TEXT = (Path(__file__).parents[1] / "configs" / "smoke.yaml").read_text()
SMOKE = yaml.safe_load(SMOKE_TEXT)
NAN, INF = float("nan"), float("inf")

# --------------------------------------------------------------------------------------------
# Configs
# --------------------------------------------------------------------------------------------

# Field path -> (kind, bounds). Counts: smallest allowed; floats: (low, low allowed, high or None);
# ranges: (low, high or None).
FIELDS: dict[tuple, tuple] = {
    ("name",): ("str", None),
    ("seed",): ("int", None),
    ("runner", "kind"): ("enum", ("process", "dask")),
    ("runner", "workers"): ("count", 1),
    ("objects_per_chunk",): ("count", 1),
    ("families", 0, "name"): ("enum", ("boxes", "shapenet_style", "meshes")),
    ("families", 0, "train_geometries"): ("count", 0),
    ("families", 0, "test_geometries"): ("count", 0),
    ("families", 0, "dynamics_per_geometry"): ("count", 1),
    ("families", 0, "box_width"): ("range", (0.002, 0.3)),
    ("families", 0, "box_length"): ("range", (0.002, 0.3)),
    ("families", 0, "shapes"): ("shapes", None),
    ("families", 0, "mesh_dir"): ("path", None),
    ("dynamics", "mass"): ("range", (1e-3, None)),
    ("dynamics", "friction"): ("range", (0.0, 2.0)),
    ("grasps", "antipodal_deg"): ("float", (0.0, False, 90.0)),
    ("grasps", "min_width"): ("float", (0.0, True, None)),
    ("grasps", "max_width"): ("float", (0.0, False, 0.08)),
    ("grasps", "force"): ("range", (0.1, 100.0)),
    **{("grasps", f): ("count", 0)
       for f in ("train_per_object", "val_per_object", "eval_per_object", "pool_per_object")},
    ("label", "mode"): ("enum", ("fast", "reference")),
    ("label", "n_directions"): ("count", 1),
    **{("label", f): ("float", (0.0, False, None))
       for f in ("acceleration", "hold_s", "close_s", "max_translation", "max_rotation_deg")},
    ("label", "solver_iterations"): ("count", 1),
    ("label", "reference_solver_iterations"): ("count", 1),
    ("features", "global_points"): ("count", 8),
    ("features", "local_points"): ("count", 4),
    ("features", "local_radius"): ("float", (0.0, False, None)),
    ("features", "scale"): ("float", (0.0, False, None)),
    ("model", "latent_dim"): ("count", 1),
    ("model", "global_dim"): ("count", 1),
    ("train", "lr"): ("float", (0.0, False, None)),
    ("train", "kl_weight"): ("float", (0.0, True, None)),
    ("train", "kl_warmup_steps"): ("count", 0),
    ("train", "epochs"): ("count", 1),
    ("train", "batch_size"): ("count", 1),
    ("evaluation", "n_steps"): ("count", 1),
    ("evaluation", "pool_size"): ("count", 1),
}
REQUIRED = [("name",), ("families",), ("families", 0, "name"),
            ("families", 0, "train_geometries"), ("families", 0, "test_geometries")]
SECTIONS = [(), ("families", 0), ("dynamics",), ("grasps",), ("label",), ("features",),
            ("model",), ("train",), ("evaluation",), ("runner",)]


def dotted(path: tuple) -> str:
    return ".".join(str(p) for p in path)


def mutate(doc: dict, path: tuple, value: object = None, delete: bool = False) -> dict:
    """A deep copy of `doc` with the value at `path` set (intermediate mappings created)."""
    doc = copy.deepcopy(doc)
    node = doc
    for key in path[:-1]:
        node = node[key] if isinstance(key, int) else node.setdefault(key, {})
    if delete:
        node.pop(path[-1], None)
    else:
        node[path[-1]] = value
    return doc


def load_text(text: str | bytes) -> tuple[Path, Config | ConfigError]:
    """Write a config file in a fresh folder and load it: the Config, or the ConfigError."""
    folder = Path(tempfile.mkdtemp(prefix="gnp-fuzz-config-"))
    path = folder / "fuzzed.yaml"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    try:
        return path, load_config(path)
    except ConfigError as e:
        return path, e
    finally:
        path.unlink()
        folder.rmdir()


def load_doc(doc: object) -> tuple[Path, Config | ConfigError]:
    return load_text(yaml.safe_dump(doc))


def assert_rejected(path: Path, result: object, field: tuple) -> None:
    """A ConfigError naming the file and `field`: either as a dotted location, or the leaf name
    in an error on its parent (model validators report on the group: `grasps: ... force: ...`)."""
    assert isinstance(result, ConfigError), f"{dotted(field)}: accepted {result!r}"
    message = str(result)
    assert message.startswith(f"{path}: invalid config"), message
    lines = [line.strip() for line in message.splitlines()[1:]]
    parent, leaf = dotted(field[:-1]), str(field[-1])
    assert any(line.startswith(f"{dotted(field)}:") or line.startswith(f"{dotted(field)}.")
               or (parent and line.startswith(f"{parent}:") and leaf in line)
               for line in lines), f"{dotted(field)} not named in:\n{message}"


def assert_clean(path: Path, result: object) -> None:
    """Either a usable Config (it hashes: the dataset key) or a ConfigError naming the file."""
    if isinstance(result, Config):
        assert len(result.hash()) == 16
    else:
        assert isinstance(result, ConfigError) and str(result).startswith(f"{path}: ")


letters = st.text(alphabet="abcdefghijklmnopqrstuvwxyz_", min_size=1, max_size=12)
anything = st.recursive(
    st.none() | st.booleans() | st.integers(-10**40, 10**40) | st.floats() | st.text(max_size=20),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(letters, inner, max_size=3),
    max_leaves=8,
)
fractional = st.floats(allow_nan=True).filter(lambda x: not math.isfinite(x) or not x.is_integer())
wordy = letters.filter(lambda s: s not in ("inf", "nan", "infinity"))  # pydantic parses those
wrong_shape = st.none() | wordy | st.lists(letters, min_size=1, max_size=3) \
    | st.dictionaries(letters, st.integers(), min_size=1, max_size=2)


def bad_values(kind: str, bounds: object) -> st.SearchStrategy:
    """Values the field must reject (+inf left out: see `test_inf_is_rejected`)."""
    if kind == "str":
        return st.none() | st.just("") | st.integers() | st.lists(letters, max_size=2)
    if kind in ("int", "count"):
        below = st.integers(-10**40, bounds - 1) if kind == "count" else st.nothing()
        return below | fractional | wrong_shape
    if kind == "enum":
        return st.none() | st.integers() | letters.filter(lambda s: s not in bounds)
    if kind == "shapes":
        return st.just([]) | st.lists(letters.filter(lambda s: s not in ALL_SHAPES), min_size=1,
                                      max_size=3) | st.integers()
    if kind == "path":
        return st.integers() | st.lists(st.integers(), min_size=1, max_size=2)
    if kind == "float":
        low, low_ok, high = bounds
        below = st.floats(max_value=low).filter(lambda x: x < low or not low_ok)
        above = st.floats(min_value=high, exclude_min=True, allow_infinity=False) if high else \
            st.nothing()
        return below | above | st.just(NAN) | wrong_shape
    low, high = bounds  # range
    pair = st.floats(low, high if high else 1e6)
    inverted = st.tuples(pair, pair).filter(lambda p: p[0] != p[1]).map(lambda p: sorted(p)[::-1])
    outside = st.floats(max_value=low).filter(lambda x: x < low).map(lambda x: [x, low])
    if high:
        outside |= st.floats(min_value=high, exclude_min=True).map(lambda x: [high, x])
    with_nan = st.sampled_from([[NAN, low], [low, NAN], [NAN, NAN]])
    wrong_length = st.lists(pair, max_size=4).filter(lambda v: len(v) != 2)
    words = st.lists(wordy, min_size=2, max_size=2)
    return inverted | outside | with_nan | wrong_length | wrong_shape | words


field_and_bad_value = st.sampled_from(sorted(FIELDS, key=dotted)).flatmap(
    lambda f: st.tuples(st.just(f), bad_values(*FIELDS[f])))


@FUZZ
@given(field_and_bad_value)
def test_invalid_field_value_is_rejected_naming_the_field(case: tuple) -> None:
    field, value = case
    path, result = load_doc(mutate(SMOKE, field, value))
    assert_rejected(path, result, field)


@FUZZ
@given(st.sampled_from(SECTIONS), letters)
def test_unknown_key_is_rejected_naming_it(section: tuple, key: str) -> None:
    group = Config.model_validate(SMOKE)
    for part in section:
        group = group[part] if isinstance(part, int) else getattr(group, part)
    if key in type(group).model_fields:
        key += "_x"
    path, result = load_doc(mutate(SMOKE, (*section, key), 1))
    assert_rejected(path, result, (*section, key))


@pytest.mark.parametrize("field", REQUIRED, ids=dotted)
def test_missing_required_field_is_named(field: tuple) -> None:
    path, result = load_doc(mutate(SMOKE, field, delete=True))
    assert_rejected(path, result, field)


def test_meshes_family_without_mesh_dir_is_named() -> None:
    path, result = load_doc(mutate(SMOKE, ("families", 0, "name"), "meshes"))
    assert_rejected(path, result, ("families", 0, "mesh_dir"))


FLOAT_FIELDS = sorted((f for f, (kind, _) in FIELDS.items() if kind == "float"), key=dotted)
RANGE_FIELDS = sorted((f for f, (kind, _) in FIELDS.items() if kind == "range"), key=dotted)


@pytest.mark.parametrize("field", FLOAT_FIELDS + RANGE_FIELDS, ids=dotted)
@pytest.mark.parametrize("value", [NAN, -INF], ids=["nan", "-inf"])
def test_nan_and_minus_inf_are_rejected(field: tuple, value: float) -> None:
    pair = [value, 1.0] if value < 0 else [value, value]
    path, result = load_doc(mutate(SMOKE, field, pair if field in RANGE_FIELDS else value))
    assert_rejected(path, result, field)


@pytest.mark.parametrize("field", FLOAT_FIELDS + RANGE_FIELDS, ids=dotted)
def test_inf_is_rejected(field: tuple) -> None:
    value = [FIELDS[field][1][0] + 0.01, INF] if field in RANGE_FIELDS else INF
    path, result = load_doc(mutate(SMOKE, field, value))
    assert_rejected(path, result, field)


@pytest.mark.parametrize("field", ["global_widths", "local_widths", "encoder_widths",
                                   "encoder_head_widths", "decoder_widths"])
@pytest.mark.parametrize("width", [0, -5])
def test_non_positive_layer_width_is_rejected(field: str, width: int) -> None:
    path, result = load_doc(mutate(SMOKE, ("model", field), [32, width]))
    assert_rejected(path, result, ("model", field))


def test_negative_seed_is_rejected() -> None:
    path, result = load_doc(mutate(SMOKE, ("seed",), -1))
    assert_rejected(path, result, ("seed",))


def _apply_all(mutations: list) -> dict:
    doc = SMOKE
    for field, value in mutations:
        try:
            doc = mutate(doc, field, value, delete=value is None and field in REQUIRED)
        except (AttributeError, TypeError, IndexError, KeyError):
            continue  # an earlier mutation replaced a parent of this field
    return doc


def _is_utf8(data: bytes) -> bool:
    try:
        data.decode()
    except UnicodeDecodeError:
        return False
    return True


mutation = st.one_of(
    st.tuples(st.sampled_from(sorted(FIELDS, key=dotted)), anything),
    st.tuples(st.sampled_from(REQUIRED), st.none()),
    st.tuples(st.sampled_from(SECTIONS).flatmap(lambda s: letters.map(lambda k: (*s, k))),
              anything),
)
yaml_text = st.text(st.characters(exclude_categories=("Cs",)), max_size=200)
spliced = st.tuples(st.integers(0, len(SMOKE_TEXT)),
                    st.sampled_from(["[", "]", "{", ": :", "\t", "\x07", "&a", "*nowhere", "'",
                                     "- x\n", "\n  ?", "%", "@", "`", "1e999", ".nan"])).map(
    lambda c: SMOKE_TEXT[:c[0]] + c[1] + SMOKE_TEXT[c[0]:])


@FUZZ
@given(st.one_of(
    st.lists(mutation, min_size=1, max_size=4).map(
        lambda ms: yaml.safe_dump(_apply_all(ms))),
    anything.filter(lambda d: not isinstance(d, dict)).map(yaml.safe_dump),  # not a mapping
    yaml_text,  # arbitrary text, mostly invalid or non-mapping YAML
    spliced,  # the smoke config with a syntax error or odd token inserted
    st.sampled_from(["", "\n", "# only a comment\n", "---\n", "~\n", "[]\n", "42\n"]),
))
def test_any_config_text_gives_a_config_or_a_config_error(text: str) -> None:
    assert_clean(*load_text(text))


@pytest.mark.parametrize("text", ["[]", "42", "- a\n- b\n", "just words", "", "# nothing\n"])
def test_non_mapping_top_level_is_rejected(text: str) -> None:
    path, result = load_text(text)
    assert isinstance(result, ConfigError)
    assert str(result).startswith(f"{path}: expected a mapping at the top level"), str(result)


@pytest.mark.parametrize("text", ["name: [x\n", "{", "a: b: c\n", "name: x\n\tseed: 1\n",
                                  "name: \x07\n", "*undefined\n", "!!python/object:os.system x"])
def test_invalid_yaml_is_rejected(text: str) -> None:
    path, result = load_text(text)
    assert isinstance(result, ConfigError)
    assert str(result).startswith(f"{path}: not valid YAML"), str(result)


@FUZZ
@given(st.binary(min_size=1, max_size=200).filter(lambda b: not _is_utf8(b)))
def test_non_utf8_bytes_give_a_config_error(data: bytes) -> None:
    assert_clean(*load_text(data))


@pytest.mark.parametrize("text", ["name: 2001-02-30\n", "seed: !!int abc\n",
                                  "label: {mode: !!bool maybe}\n", "name: !!timestamp x\n"])
def test_unconstructible_yaml_values_give_a_config_error(text: str) -> None:
    assert_clean(*load_text(text))


def test_deeply_nested_yaml_gives_a_config_error() -> None:
    assert_clean(*load_text("[" * 5000))


# --------------------------------------------------------------------------------------------
# Mesh files
# --------------------------------------------------------------------------------------------

BOX = trimesh.creation.box(extents=[0.05, 0.04, 0.03])


def obj_text(vertices: np.ndarray, faces: np.ndarray) -> str:
    """OBJ text (1-based faces; coordinates written with repr, so nan/inf stay nan/inf)."""
    return "".join(f"v {x!r} {y!r} {z!r}\n" for x, y, z in vertices.tolist()) + \
        "".join(f"f {a} {b} {c}\n" for a, b, c in faces.tolist())


def box_obj(vertices: np.ndarray) -> bytes:
    return obj_text(vertices, BOX.faces + 1).encode()


def box_obj_with_face_to(vertex: int) -> bytes:
    """The box plus a face using OBJ vertex number `vertex` (the box has vertices 1..8)."""
    return obj_text(BOX.vertices, np.vstack([BOX.faces + 1, [[1, 2, vertex]]])).encode()


def binary_stl(triangles: np.ndarray) -> bytes:
    return b"\0" * 80 + struct.pack("<I", len(triangles)) + b"".join(
        struct.pack("<12fH", *np.zeros(3), *t.ravel(), 0) for t in triangles)


def _with(vertices: np.ndarray, index: int, value: float) -> np.ndarray:
    vertices = vertices.copy()
    vertices.flat[index % vertices.size] = value
    return vertices


mesh_ext = st.sampled_from([".obj", ".stl", ".ply", ".glb"])
non_finite = st.sampled_from([NAN, INF, -INF])
# (extension, contents, words one of which the rejection reason must contain)
BAD_FILES = st.one_of(
    st.tuples(mesh_ext | st.just(".urdf"), st.binary(max_size=600), st.just(None)),
    st.tuples(mesh_ext, st.just(b""), st.just(("empty file",))),
    st.tuples(st.just(".glb"), st.binary(max_size=300).map(lambda b: b"glTF\x02\0\0\0" + b),
              st.just(None)),
    st.tuples(st.just(".obj"), st.tuples(st.integers(0, 23), non_finite).map(
        lambda c: box_obj(_with(BOX.vertices, *c))), st.just(("non-finite",))),
    st.tuples(st.just(".ply"), st.tuples(st.integers(0, 23), non_finite).map(
        lambda c: trimesh.exchange.ply.export_ply(
            trimesh.Trimesh(_with(BOX.vertices, *c), BOX.faces, process=False), encoding="ascii")),
        st.just(("non-finite",))),
    st.tuples(st.just(".stl"), st.tuples(st.integers(0, 107), non_finite).map(
        lambda c: binary_stl(_with(BOX.triangles, *c))), st.just(("non-finite",))),
    st.tuples(st.just(".obj"), (st.integers(9, 10**6) | st.integers(-10**6, -9)).map(
        box_obj_with_face_to), st.just(("out of bounds",))),
    st.tuples(st.just(".obj"), st.floats(1e3, 1e30).map(lambda s: box_obj(BOX.vertices * s)),
              st.just(("too large",))),
    st.tuples(st.just(".obj"), st.floats(1e20, 1e30).map(lambda t: box_obj(BOX.vertices + t)),
              st.just(("degenerate",))),
    st.tuples(st.just(".obj"), st.tuples(
        st.lists(st.floats(-0.1, 0.1), min_size=8, max_size=8),
        st.tuples(*[st.floats(-1, 1)] * 3).filter(lambda d: np.linalg.norm(d) > 0.1),
    ).map(lambda c: box_obj(np.outer(c[0], c[1]))), st.just(("degenerate",))),
    st.tuples(st.just(".obj"), st.floats(0.01, 0.2).map(lambda s: obj_text(
        np.array([[0, 0, 0], [s, 0, 0], [0, s, 0], [s, s, 0]]), np.array([[1, 2, 3], [2, 4, 3]])
    ).encode()), st.just(("not watertight", "degenerate"))),
)
GENERIC_REASONS = ("cannot be read", "empty", "non-finite", "not watertight", "degenerate",
                   "too large", "URDF")


def write_bad_files(folder: Path, files: list) -> dict[str, tuple]:
    expected = {}
    for i, (ext, data, words) in enumerate(files):
        name = f"bad{i:02d}{ext}"
        (folder / name).write_bytes(data)
        expected[name] = words or GENERIC_REASONS
    return expected


def snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


NOISE = np.random.default_rng(0).bytes(600)
ONE_OF_EACH = [  # every class at least once, whatever hypothesis draws
    *[(ext, NOISE, None) for ext in (".obj", ".stl", ".ply", ".glb", ".urdf")],
    (".stl", b"", ("empty file",)),
    (".obj", box_obj(_with(BOX.vertices, 4, NAN)), ("non-finite",)),
    (".obj", box_obj_with_face_to(99), ("out of bounds",)),
    (".obj", box_obj(BOX.vertices * 1e30), ("too large",)),
    (".obj", box_obj(BOX.vertices + 1e30), ("degenerate",)),
    (".obj", box_obj(np.outer(np.linspace(0, 0.1, 8), [1, 2, 3])), ("degenerate",)),
]


@FUZZ
@given(st.lists(BAD_FILES, min_size=1, max_size=6), st.floats(0.01, 0.2))
@example(ONE_OF_EACH, 0.05)
def test_mesh_folder_rejects_each_bad_file_with_its_reason(files: list, side: float) -> None:
    with tempfile.TemporaryDirectory(prefix="gnp-fuzz-meshes-") as tmp:
        folder = Path(tmp)
        trimesh.creation.box(extents=[side, 0.03, 0.02]).export(folder / "good_box.obj")
        expected = write_bad_files(folder, files)
        before = snapshot(folder)

        geometries, rejections = load_mesh_dir(folder)

        assert snapshot(folder) == before, "the folder must be left as it was"
        assert [g.geometry_id for g in geometries] == ["good_box"], rejections
        for g in geometries:
            check_geometry(g.mesh, g.geometry_id)
            assert np.allclose(g.mesh.bounds.mean(axis=0), 0, atol=1e-9)
        reasons = {r.path.name: r.reason for r in rejections}
        assert sorted(reasons) == sorted(expected)
        for name, reason in reasons.items():
            assert reason.startswith(f"{name}: ") and len(reason) > len(name) + 2, reason
            assert any(w in reason for w in expected[name]), f"{reason!r}, not {expected[name]}"


@settings(FUZZ, max_examples=15)
@given(st.lists(BAD_FILES, min_size=1, max_size=4))
def test_mesh_folder_of_bad_files_fails_before_writing_anything(files: list) -> None:
    with tempfile.TemporaryDirectory(prefix="gnp-fuzz-inputs-") as tmp:
        meshes, out = Path(tmp) / "meshes", Path(tmp) / "out" / "dataset"
        meshes.mkdir()
        write_bad_files(meshes, files)
        before = snapshot(meshes)
        cfg = Config.model_validate(mutate(SMOKE, ("families",), [
            {"name": "meshes", "train_geometries": 1, "test_geometries": 1, "mesh_dir": str(meshes)}
        ]))
        with pytest.raises(ConfigError, match=r"mesh_dir .*meshes: 0 usable meshes, 2 needed"):
            check_inputs(cfg, out)
        assert snapshot(meshes) == before
        assert not out.exists() or not os.listdir(out), "no dataset files after a failed check"
        assert sorted(p.name for p in Path(tmp).rglob("*") if p.is_file()) == sorted(before)


@pytest.mark.parametrize("kind", ["missing", "a file"])
def test_unusable_mesh_dir_fails_before_writing_anything(tmp_path: Path, kind: str) -> None:
    meshes = tmp_path / "meshes"
    if kind == "a file":
        meshes.write_text("not a folder")
    cfg = Config.model_validate(mutate(SMOKE, ("families",), [
        {"name": "meshes", "train_geometries": 1, "test_geometries": 0, "mesh_dir": str(meshes)}]))
    with pytest.raises(ConfigError, match=r"families.meshes.mesh_dir .*meshes"):
        check_inputs(cfg, tmp_path / "out")
    assert not os.listdir(tmp_path / "out")
