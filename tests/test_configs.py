"""Every YAML file under configs/ loads, and its meaning is pinned: a config's hash names its
models, datasets and sweeps, so an edit to a base (or to a user config an ablation extends) that
changes another config's hash must fail here rather than silently start a new experiment.

configs/base/ holds fragments (data and evaluation sizes, no `name`) that are only extended: they
are loaded as parents only (`gnp.config._resolve`), never validated as configs. Every other file
is a full config, loaded with `load_config` and pinned in `HASHES` under its `name`, which is also
its file name."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from pydantic import ValidationError

from gnp.config import Config, ConfigError, _resolve, load_config

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
BASE = CONFIGS / "base"
ABLATIONS = CONFIGS / "ablations"

HASHES: dict[str, tuple[str, str]] = {
    # name: (Config.hash(), Config.data_hash())
    "boxes": ("32f37c5937c7021b", "f1e90efa1ac86771"),
    "boxes_cpu": ("ab7a1053ce96899b", "5376073e21c3f144"),
    "boxes_cpu_dynamics": ("78b457aac818db0b", "5376073e21c3f144"),
    "boxes_cpu_dynamics_raw": ("3b9450c85f8cbf06", "5376073e21c3f144"),
    "boxes_cpu_dynamics_small_t": ("4c33e312f5ecceef", "5376073e21c3f144"),
    "boxes_cpu_dynamics_synthetic": ("a6b42e399b1e78b3", "5376073e21c3f144"),
    "boxes_cpu_dynamics_synthetic_frozen_512": ("b210574e04a5ab8a", "5376073e21c3f144"),
    "boxes_cpu_dynamics_synthetic_frozen_small_t": ("8ac67aa3ec3ea2d0", "5376073e21c3f144"),
    "boxes_cpu_distil": ("cfa03acd719d1ca6", "5376073e21c3f144"),
    "boxes_cpu_distil_last": ("72a52d5a493620f7", "5376073e21c3f144"),
    "boxes_cpu_distil_long": ("8bbfbf5b957e9d9c", "5376073e21c3f144"),
    "boxes_cpu_distil_long_seed1": ("7089fd9b1d025d30", "0f6ef537239fdaa9"),
    "boxes_cpu_distil_full": ("96be0b9aa13fa160", "5376073e21c3f144"),
    "boxes_cpu_distil_box": ("69677c17bcbc1d00", "5376073e21c3f144"),
    "boxes_cpu_distil_box_ig": ("073c871e54a224fb", "5376073e21c3f144"),
    "boxes_cpu_distil_box_wide": ("eb915d88cb07385a", "5376073e21c3f144"),
    "boxes_cpu_distil_box_wide_32": ("44395e873a91206d", "5376073e21c3f144"),
    "boxes_cpu_distil_box_wide_own_ig": ("8c67006c6dc54390", "5376073e21c3f144"),
    "boxes_mini_distil_wide": ("02747fe3ab84b6c7", "47bb7c503577afb5"),
    "boxes_mini_distil_wide_own_ig": ("8c3b680a5546a81b", "47bb7c503577afb5"),
    "boxes_cpu_distil_box_sites": ("2de15953cf06ebb8", "5376073e21c3f144"),
    "boxes_cpu_elbo": ("1cf4eabedacd24b4", "5376073e21c3f144"),
    "boxes_cpu_posterior": ("ef9b86ac2590e282", "5376073e21c3f144"),
    "boxes_cpu_posterior_seed1": ("775b085913e524a0", "0f6ef537239fdaa9"),
    "cluster_example": ("a41b3809476f0501", "bd1261c83c1e5525"),
    "shapenet_cpu": ("6cb7306497ee781c", "3b4eef1fef3ef731"),
    "shapenet_cpu_200_test": ("859644359cf7bdc1", "01df06113951af32"),
    "shapenet_cpu_200_test_importance": ("56029f98aa616274", "01df06113951af32"),
    "shapenet_cpu_distil": ("ad694fd78d0dc5a3", "3b4eef1fef3ef731"),
    "shapenet_cpu_distil_box": ("df16b4779cfceb77", "3b4eef1fef3ef731"),
    "shapenet_cpu_distil_box_seed1": ("984d7a9391593271", "3e95911078ba78e1"),
    "boxes_cpu_distil_box_seed1": ("8f22630bf4fa6a58", "0f6ef537239fdaa9"),
    "shapenet_cpu_distil_seed1": ("e95312ffe48dfef7", "3e95911078ba78e1"),
    "shapenet_cpu_dynamics": ("0fa893021bef39a1", "3b4eef1fef3ef731"),
    "shapenet_cpu_dynamics_small_t": ("3f920d1e4a6f5aee", "3b4eef1fef3ef731"),
    "shapenet_cpu_dynamics_synthetic": ("46ae4ef79c2cf000", "3b4eef1fef3ef731"),
    "shapenet_cpu_dynamics_synthetic_long": ("ce209e07032369fb", "3b4eef1fef3ef731"),
    "shapenet_cpu_dynamics_synthetic_long_frozen": ("c028358b3264b6d1", "3b4eef1fef3ef731"),
    "shapenet_cpu_dynamics_synthetic_long_frozen_512": ("c00d97f08aff085f", "3b4eef1fef3ef731"),
    "shapenet_cpu_dynamics_synthetic_long_frozen_refined": ("78c9e780bfe3d59e", "3b4eef1fef3ef731"),
    "shapenet_cpu_dynamics_synthetic_long_frozen_small_t": ("71a9dc980afe9335", "3b4eef1fef3ef731"),
    "shapenet_cpu_dynamics_synthetic_long_small_t": ("8a49ec1a30e09513", "3b4eef1fef3ef731"),
    "shapenet_cpu_dynamics_synthetic_only": ("14f354a51470bdd2", "3b4eef1fef3ef731"),
    "shapenet_cpu_dynamics_synthetic_only_frozen": ("1a223b375fe3b84e", "3b4eef1fef3ef731"),
    "shapenet_cpu_elbo": ("2ac00f7de5d1a63e", "3b4eef1fef3ef731"),
    "shapenet_cpu_elbo_authors": ("8a08eb8a59910fc3", "3b4eef1fef3ef731"),
    "shapenet_cpu_pool_max_mean": ("01d627eefeed2960", "01df06113951af32"),
    "shapenet_cpu_pool_max_mean_importance": ("9d56f6718b7db091", "01df06113951af32"),
    "shapenet_cpu_pool_mean": ("d5657e030bf217db", "01df06113951af32"),
    "shapenet_cpu_posterior": ("63d1b26cbf7fb034", "3b4eef1fef3ef731"),
    "shapenet_cpu_posterior_seed1": ("fb071ae9c14c1b61", "3e95911078ba78e1"),
    "shapenet_style": ("5d8c45b0d0307c31", "0242279dd4ca13df"),
    "smoke": ("b50942d233eb1246", "bd1261c83c1e5525"),
}
"""Measured before configs/ was regrouped (commit ed23528, flat files with `extends` chains), so
the regrouping changed no config's meaning; configs added or changed since carry their hash at
that commit (shapenet_cpu_distil: 8 histories, 40 epochs). A change here is a new experiment:
give it a new name."""


USER_CONFIGS = {"smoke", "boxes_cpu", "shapenet_cpu", "boxes", "shapenet_style", "cluster_example"}
"""The configs at the top of configs/, the ones the README and Makefile name."""

VARIANTS: dict[str, tuple[str, set[str]]] = {
    "boxes_cpu_posterior_seed1": ("boxes_cpu_posterior", {"name", "seed", "families"}),
    "shapenet_cpu_posterior_seed1": ("shapenet_cpu_posterior", {"name", "seed", "families"}),
    "shapenet_cpu_distil": ("shapenet_cpu_posterior", {"name", "train.distil_weight", "train.distil_particles",
                                                       "train.distil_histories", "train.epochs", "train.patience",
                                                       "evaluation.gnp_information_gain"}),
    "shapenet_cpu_distil_seed1": ("shapenet_cpu_distil", {"name", "seed", "families"}),
    "boxes_cpu_distil": ("boxes_cpu_posterior", {"name", "train.distil_weight", "train.distil_particles",
                                                 "train.distil_histories", "train.epochs", "train.patience",
                                                 "evaluation.gnp_information_gain"}),
    "boxes_cpu_distil_last": ("boxes_cpu_distil", {"name", "train.epochs", "train.checkpoint"}),
    "boxes_cpu_distil_long": ("boxes_cpu_distil", {"name", "train.epochs", "train.lr_schedule",
                                                   "train.checkpoint"}),
    "boxes_cpu_distil_long_seed1": ("boxes_cpu_distil_long", {"name", "seed", "families"}),
    "boxes_cpu_distil_full": ("boxes_cpu_distil_long", {"name", "model.encoder_covariance"}),
    "boxes_cpu_distil_box": ("boxes_cpu_distil_long", {"name", "model.encoder_covariance",
                                                       "model.encoder_support"}),
    "boxes_cpu_distil_box_seed1": ("boxes_cpu_distil_box", {"name", "seed", "families"}),
    "boxes_cpu_distil_box_ig": ("boxes_cpu_distil_box", {"name", "train.distil_ig_fraction"}),
    "boxes_cpu_distil_box_wide": ("boxes_cpu_distil_box", {"name", "model.encoder_widths",
                                                            "model.encoder_head_widths"}),
    "boxes_cpu_distil_box_wide_32": ("boxes_cpu_distil_box_wide", {"name", "train.distil_histories"}),
    "boxes_cpu_distil_box_wide_own_ig": ("boxes_cpu_distil_box_wide", {
        "name", "train.distil_own_ig_epochs", "train.distil_own_ig_histories"}),
    "boxes_mini_distil_wide_own_ig": ("boxes_mini_distil_wide", {
        "name", "train.distil_own_ig_epochs", "train.distil_own_ig_histories"}),
    "boxes_cpu_distil_box_sites": ("boxes_cpu_distil_box", {"name", "model.encoder_pool"}),
    "shapenet_cpu_distil_box_seed1": ("shapenet_cpu_distil_box", {"name", "seed", "families"}),
    "shapenet_cpu_distil_box": ("shapenet_cpu_distil", {"name", "model.encoder_covariance",
                                                        "model.encoder_support", "train.epochs",
                                                        "train.lr_schedule", "train.checkpoint"}),
}
"""Ablations that repeat another ablation's settings (an ablation extends no ablation) and must
differ from it only in these fields (dotted; a group covers its fields): an edit to the one that
is not repeated in the other fails here."""


def yaml_files() -> list[Path]:
    return sorted(CONFIGS.rglob("*.yaml"))


def full_configs() -> list[Path]:
    return [p for p in yaml_files() if BASE not in p.parents]


def parents(path: Path) -> list[Path]:
    """The files `path` extends directly, resolved."""
    extends = yaml.safe_load(path.read_text(encoding="utf-8")).get("extends") or []
    return [(path.parent / p).resolve() for p in ([extends] if isinstance(extends, str) else extends)]


def rel(path: Path) -> str:
    return str(path.relative_to(CONFIGS))


@pytest.mark.parametrize("path", full_configs(), ids=rel)
def test_every_config_loads_with_its_pinned_hash(path):
    cfg = load_config(path)
    assert cfg.name == path.stem, f"{rel(path)}: name {cfg.name!r} is not its file name"
    assert cfg.name in HASHES, f"{rel(path)}: pin its hashes in HASHES: {cfg.hash()!r}, {cfg.data_hash()!r}"
    assert (cfg.hash(), cfg.data_hash()) == HASHES[cfg.name], (
        f"{rel(path)} changed meaning: hash {cfg.hash()}, data hash {cfg.data_hash()} (pinned "
        f"{HASHES[cfg.name]}); a parent's edit changed it, or it is a new experiment")


def test_every_pinned_config_has_a_file():
    assert sorted(HASHES) == sorted(p.stem for p in full_configs())


@pytest.mark.parametrize("path", sorted(BASE.rglob("*.yaml")), ids=rel)
def test_bases_are_fragments_extended_by_a_config(path):
    data = _resolve(path)
    assert data and "name" not in data, f"{rel(path)}: a base has no name (it is not run alone)"
    with pytest.raises(ConfigError, match="name"):
        load_config(path)
    users = [p for p in yaml_files() if path.resolve() in parents(p)]
    assert users, f"{rel(path)}: no config extends it"


def test_ablations_extend_bases_and_user_configs_only():
    """An ablation states everything it changes over bases (and, where it is one experiment's
    variant, that user config): editing one ablation never changes another."""
    for path in yaml_files():
        for parent in parents(path):
            assert parent.is_file(), f"{rel(path)}: extends a missing {parent}"
            assert ABLATIONS not in parent.parents, f"{rel(path)} extends the ablation {rel(parent)}"
            if BASE in path.parents:
                assert BASE in parent.parents, f"the base {rel(path)} extends {rel(parent)}"


def test_the_top_level_holds_the_user_configs_which_extend_bases_only():
    assert {p.stem for p in CONFIGS.glob("*.yaml")} == USER_CONFIGS
    assert {p.name for p in CONFIGS.iterdir() if p.is_dir()} == {"base", "ablations"}
    for name in USER_CONFIGS:
        for parent in parents(CONFIGS / f"{name}.yaml"):
            assert BASE in parent.parents, f"{name}.yaml extends {rel(parent)}, not a base"


def leaves(data: dict, prefix: str = "") -> dict[str, object]:
    out: dict[str, object] = {}
    for key, value in data.items():
        if isinstance(value, dict) and value:
            out |= leaves(value, f"{prefix}{key}.")
        else:
            out[prefix + key] = value
    return out


@pytest.mark.parametrize("name", sorted(VARIANTS))
def test_repeated_ablations_differ_only_where_they_say(name):
    of, fields = VARIANTS[name]
    configs = {p.stem: p for p in full_configs()}
    a, b = (leaves(load_config(configs[n]).model_dump(mode="json")) for n in (of, name))
    differ = {key for key in a.keys() | b.keys() if a.get(key) != b.get(key)}
    covered = {key for key in differ if any(key == f or key.startswith(f + ".") for f in fields)}
    assert differ == covered, f"{name} differs from {of} in {sorted(differ - covered)}: repeat the edit"


def test_extends_takes_a_list_merged_left_to_right(tmp_path):
    (tmp_path / "a.yaml").write_text("seed: 1\ntrain: {epochs: 5, batch_size: 3}\n"
                                     "families: [{name: boxes, train_geometries: 2, test_geometries: 1}]\n")
    (tmp_path / "b.yaml").write_text("seed: 2\ntrain: {epochs: 7}\n")
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "c.yaml").write_text("extends: [../a.yaml, ../b.yaml]\nname: c\n"
                                             "train: {patience: 4}\n")
    cfg = load_config(tmp_path / "sub" / "c.yaml")
    assert (cfg.seed, cfg.train.epochs, cfg.train.batch_size, cfg.train.patience) == (2, 7, 3, 4)
    assert cfg.families[0].train_geometries == 2
    (tmp_path / "d.yaml").write_text("extends: [b.yaml, a.yaml]\nname: d\n")
    assert (load_config(tmp_path / "d.yaml").seed, load_config(tmp_path / "d.yaml").train.epochs) == (1, 5)
    # a diamond is no cycle: e extends a twice, through f and directly
    (tmp_path / "f.yaml").write_text("extends: a.yaml\ntrain: {epochs: 9}\n")
    (tmp_path / "e.yaml").write_text("extends: [f.yaml, a.yaml]\nname: e\n")
    assert load_config(tmp_path / "e.yaml").train.epochs == 5
    # a single string is one parent, as before
    (tmp_path / "g.yaml").write_text("extends: a.yaml\nname: g\n")
    assert load_config(tmp_path / "g.yaml").seed == 1


def test_extends_errors_name_the_file(tmp_path):
    (tmp_path / "a.yaml").write_text("name: a\n")
    (tmp_path / "orphan.yaml").write_text("extends: [a.yaml, missing.yaml]\nname: x\n")
    with pytest.raises(ConfigError, match=r"orphan\.yaml: extends: missing\.yaml: config file not found"):
        load_config(tmp_path / "orphan.yaml")
    (tmp_path / "self.yaml").write_text("extends: [a.yaml, self.yaml]\nname: x\n")
    with pytest.raises(ConfigError, match=r"self\.yaml: extends: self\.yaml extends itself"):
        load_config(tmp_path / "self.yaml")
    (tmp_path / "p.yaml").write_text("extends: q.yaml\nname: p\n")
    (tmp_path / "q.yaml").write_text("extends: [a.yaml, p.yaml]\n")
    cycle = r"q\.yaml: extends: p\.yaml makes a cycle: .*p\.yaml -> .*q\.yaml -> .*p\.yaml"
    with pytest.raises(ConfigError, match=cycle):
        load_config(tmp_path / "p.yaml")
    (tmp_path / "bad.yaml").write_text("extends: {a: 1}\nname: x\n")
    with pytest.raises(ConfigError, match=r"bad\.yaml: extends: expected a file name or a list"):
        load_config(tmp_path / "bad.yaml")
    (tmp_path / "bad2.yaml").write_text("extends: [a.yaml, 3]\nname: x\n")
    with pytest.raises(ConfigError, match=r"bad2\.yaml: extends: expected a file name or a list"):
        load_config(tmp_path / "bad2.yaml")


def test_a_richer_q_is_refused_where_it_cannot_run():
    """A full-covariance q or a q on the prior box cannot be refined, and the prior box needs the
    posterior objective: the config says so before any work starts."""
    base = load_config(CONFIGS / "ablations" / "boxes" / "boxes_cpu_distil_box.yaml").model_dump(mode="json")
    refined = {**base, "evaluation": {**base["evaluation"], "gnp_refine_steps": 2}}
    with pytest.raises(ValidationError, match="gnp_refine_steps: refining works on a diagonal q"):
        Config.model_validate(refined)
    latent_full = {**refined, "model": {**base["model"], "encoder_support": "latent"}}
    with pytest.raises(ValidationError, match="gnp_refine_steps: refining works on a diagonal q"):
        Config.model_validate(latent_full)
    diagonal_box = {**refined, "model": {**base["model"], "encoder_covariance": "diagonal"}}
    with pytest.raises(ValidationError, match="refining works on a q in the latent"):
        Config.model_validate(diagonal_box)
    elbo = {**base, "train": {**base["train"], "objective": "elbo", "distil_weight": 0.0}}
    with pytest.raises(ValidationError, match="encoder_support: 'prior_box' is trained by the posterior"):
        Config.model_validate(elbo)
