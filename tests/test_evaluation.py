"""The sweep's bookkeeping: points and their keys, the sweep ID, per-step aggregation, and the names
its results are read by (docs/design.md §8, §9)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pandas as pd
import pytest

from gnp.config import Config
from gnp.evaluation.names import OLD_NAMES, STEP_METRICS, current_names, point_params
from gnp.evaluation.parity import COLUMNS as PARITY_COLUMNS
from gnp.evaluation.parity import bootstrap_gaps, parity_table
from gnp.evaluation.runner import Point, aggregate
from gnp.evaluation.sweep import SweepStore, metrics_table, points, sweep_id, timing_table
from gnp.models.registry import FamilyModels

CONFIG = {"name": "identity", "families": [{"name": "boxes", "train_geometries": 2, "test_geometries": 2}],
          "evaluation": {"particle_counts": [10, 1000], "pf_sources": ["replay", "random"],
                         "pf_algorithms": ["sis"]}}
MODELS = {"boxes": FamilyModels(family="boxes", gnp="models:/gnp-boxes-gnp/1",
                                observation="models:/gnp-boxes-observation/1", digest="ab" * 32)}


def config(**evaluation) -> Config:
    return Config.model_validate(CONFIG | {"evaluation": CONFIG["evaluation"] | evaluation})


def test_point_keys_name_the_belief_algorithm_particles_and_source():
    assert Point("gnp", "ig").key == "gnp-ig"
    assert Point("gnp", "random").key == "gnp-random"
    assert Point("pf", "ig", 1000, "ibis", replay=True).key == "pf-ibis-1000-replay"
    assert Point("pf", "random", 10, "sis").key == "pf-sis-10-random"
    with pytest.raises(ValueError, match="belief"):
        Point("mc", "ig")
    with pytest.raises(ValueError, match="n_particles"):
        Point("pf", "ig")


def test_points_of_a_config_come_in_a_fixed_order():
    assert [p.key for p in points(config())] == [
        "gnp-random", "gnp-ig", "pf-sis-10-replay", "pf-sis-10-random", "pf-sis-1000-replay",
        "pf-sis-1000-random"]
    replaying = [p for p in points(config()) if p.replay]
    assert all(p.strategy == "ig" and p.belief == "pf" for p in replaying)
    assert [p.key for p in points(config(strategies=["random"]))][:2] == ["gnp-random", "gnp-ig"], \
        "a replaying PF needs the GNP's IG point, whatever the strategies"


def test_sweep_id_is_the_config_and_the_weights():
    """The same config and weights give the same ID (a resumed sweep finds its points); any
    field that changes results, or other weights, give another; runtime fields do not count."""
    cfg = config()
    assert sweep_id(cfg, MODELS) == "d03e529319e976fe", "the IDs of sweeps already on disk"
    assert sweep_id(Config.model_validate(CONFIG), MODELS) == sweep_id(cfg, MODELS)
    runtime = cfg.model_copy(update={"runner": cfg.runner.model_copy(update={"workers": 7}),
                                     "objects_per_chunk": 3,
                                     "train": cfg.train.model_copy(update={"num_workers": 3})})
    assert sweep_id(runtime, MODELS) == sweep_id(cfg, MODELS)
    assert sweep_id(config(pool_size=10), MODELS) != sweep_id(cfg, MODELS)
    assert sweep_id(config(pf_algorithms=["ibis"]), MODELS) != sweep_id(cfg, MODELS)
    assert sweep_id(config(gnp_samples=32), MODELS) == sweep_id(cfg, MODELS), "the default's"
    assert sweep_id(config(gnp_samples=512), MODELS) != sweep_id(cfg, MODELS)
    assert sweep_id(config(gnp_refine_steps=0), MODELS) == sweep_id(cfg, MODELS)
    assert sweep_id(config(gnp_refine_steps=20), MODELS) != sweep_id(cfg, MODELS)
    assert sweep_id(config(gnp_importance_samples=0), MODELS) == sweep_id(cfg, MODELS)
    assert sweep_id(config(gnp_importance_samples=512), MODELS) != sweep_id(cfg, MODELS)
    weighted = config(gnp_importance_samples=512, gnp_information_gain="weighted")
    assert sweep_id(config(gnp_importance_samples=512, gnp_information_gain="encoder"), MODELS) \
        == sweep_id(config(gnp_importance_samples=512), MODELS)
    assert sweep_id(weighted, MODELS) != sweep_id(config(gnp_importance_samples=512), MODELS)
    assert sweep_id(config(front_importance_samples=[]), MODELS) == sweep_id(cfg, MODELS)
    assert sweep_id(config(front_importance_samples=[32]), MODELS) != sweep_id(cfg, MODELS)
    with pytest.raises(ValueError, match="gnp_information_gain.*gnp_importance_samples > 0"):
        config(gnp_information_gain="weighted")
    other = {"boxes": replace(MODELS["boxes"], digest="cd" * 32)}
    assert sweep_id(cfg, other) != sweep_id(cfg, MODELS)
    renumbered = {"boxes": replace(MODELS["boxes"], gnp="models:/gnp-boxes-gnp/9")}
    assert sweep_id(cfg, renumbered) == sweep_id(cfg, MODELS), "weights, not version numbers"


def test_pf_methods_the_old_name_of_pf_algorithms_still_reads_and_hashes_alike():
    evaluation = {k: v for k, v in CONFIG["evaluation"].items() if k != "pf_algorithms"}
    old = Config.model_validate(CONFIG | {"evaluation": evaluation | {"pf_methods": ["sis"]}})
    new = config()
    assert old.evaluation.pf_algorithms == new.evaluation.pf_algorithms == ("sis",)
    assert old.hash() == new.hash() == "204df29a0dda6088"
    dumped = new.model_dump(mode="json")["evaluation"]
    assert dumped["pf_methods"] == ["sis"] and "pf_algorithms" not in dumped, \
        "dumped (manifests, MLflow params, hashes) under the old name"
    assert Config.model_validate(new.model_dump(mode="json")) == new
    with pytest.raises(ValueError, match="either pf_algorithms or pf_methods"):
        config(pf_methods=["ibis"])


def per_object() -> pd.DataFrame:
    """Five objects scored at steps 0 and 3 and not at step 1; one has no stable evaluation grasp
    at step 3 (no AP), one no grasp under 10 N, and regret only where the min-force grasp held."""
    nan = np.nan
    rows = []
    for i, (ap0, ap3) in enumerate([(0.5, 0.9), (0.6, nan), (0.2, 0.7), (0.9, 1.0), (0.4, 0.8)]):
        rows.append({"object_id": f"o{i}", "step": 0, "scored": True, "ap": ap0,
                     "success_f20": float(i % 2), "success_f15": 0.0, "success_f10": nan if i == 4 else 0.0,
                     "minforce_success_mc": float(i < 2), "minforce_regret_mc": 0.1 * i if i < 2 else nan,
                     "minforce_success_ml": 1.0, "minforce_regret_ml": 0.2})
        rows.append({"object_id": f"o{i}", "step": 1, "scored": False})
        rows.append({"object_id": f"o{i}", "step": 3, "scored": True, "ap": ap3,
                     "success_f20": 1.0, "success_f15": float(i != 0), "success_f10": float(i == 3),
                     "minforce_success_mc": 1.0, "minforce_regret_mc": 0.05 * i,
                     "minforce_success_ml": float(i != 2), "minforce_regret_ml": nan if i == 2 else 0.3})
    return pd.DataFrame(rows)


def test_aggregate_gives_ap_quartiles_and_mean_rates_per_scored_step():
    table = per_object()
    out = aggregate(table, "mc")
    assert list(out.columns) == ["step", *STEP_METRICS]
    assert out["step"].tolist() == [0, 3], "unscored steps are left out"
    for step, row in out.set_index("step").iterrows():
        rows = table[table["step"] == step]
        ap = rows["ap"].dropna().to_numpy()
        assert row["ap_median"] == pytest.approx(np.median(ap))
        assert row["ap_q25"] == pytest.approx(np.quantile(ap, 0.25))
        assert row["ap_q75"] == pytest.approx(np.quantile(ap, 0.75))
        for name in ("success_f20", "success_f15", "success_f10"):
            assert row[name] == pytest.approx(np.nanmean(rows[name].to_numpy(dtype=float)))
        assert row["minforce_success"] == pytest.approx(rows["minforce_success_mc"].mean())
        assert row["minforce_regret"] == pytest.approx(np.nanmean(rows["minforce_regret_mc"].to_numpy(float)))
    at3 = out.set_index("step").loc[3]
    assert (at3["ap_median"], at3["ap_q25"], at3["ap_q75"]) == pytest.approx((0.85, 0.775, 0.925))
    assert at3["success_f15"] == pytest.approx(0.8) and at3["minforce_regret"] == pytest.approx(0.1)
    assert aggregate(table, "ml").set_index("step").loc[3, "minforce_success"] == pytest.approx(0.8)
    with pytest.raises(ValueError, match="planner"):
        aggregate(table, "greedy")


def test_sweep_tables_and_params_carry_only_the_current_names(tmp_path):
    gnp, pf = Point("gnp", "ig"), Point("pf", "ig", 10, "sis", replay=True)
    records = per_object().assign(update_wall_s=0.01, update_cpu_s=0.02)
    results = {("boxes", gnp): records, ("boxes", pf): records}
    metrics = metrics_table(results, ("mc",))
    timings = timing_table(results)
    assert set(metrics["belief"]) == {"gnp", "pf"}
    assert timings[["key", "belief", "pf_algorithm"]].values.tolist() == [
        ["gnp-ig", "gnp", "ibis"], ["pf-sis-10-replay", "pf", "sis"]]
    assert point_params("boxes", pf, "mc") == {
        "belief": "pf", "strategy": "ig", "n_particles": "10", "pf_algorithm": "sis", "replay": "True",
        "planner": "mc", "family": "boxes", "point": "pf-sis-10-replay"}
    params = point_params("boxes", gnp, "ml")
    assert (params["belief"], params["pf_algorithm"]) == ("gnp", "")
    store = SweepStore(tmp_path)
    written = [pd.read_csv(store.write_table(name, table))
               for name, table in {"step_metrics.csv": metrics, "timings.csv": timings}.items()]
    for columns in (*map(set, written), set(point_params("boxes", pf, "mc")), set(params)):
        assert {"belief", "pf_algorithm"} <= columns and not set(OLD_NAMES) & columns, \
            "new sweeps write only the current names"


def test_current_names_read_what_older_sweeps_logged_under_the_old_names(tmp_path):
    old = pd.DataFrame({"key": ["gnp-ig", "pf-sis-10-replay"], "method": ["gnp", "pf"],
                        "pf_method": ["", "sis"]})
    current = current_names(old)
    assert current.columns.tolist() == ["key", "belief", "pf_algorithm"], "the old names are dropped"
    assert current.values.tolist() == [["gnp-ig", "gnp", ""], ["pf-sis-10-replay", "pf", "sis"]]
    assert "belief" in current and "belief" not in old, "the table given is left as it was"
    both = old.assign(belief=[None, "pf"], pf_algorithm=[None, "sis"])  # a sweep that wrote both
    assert current_names(both)[["belief", "pf_algorithm"]].values.tolist() == [["gnp", ""], ["pf", "sis"]]
    assert current_names(pd.DataFrame({"key": []})).columns.tolist() == ["key"]
    old.assign(n_particles=[0, 10]).to_csv(tmp_path / "timings.csv", index=False)  # a sweep before the rename
    loaded = SweepStore(tmp_path).read_table("timings.csv")
    assert loaded[["key", "belief", "pf_algorithm"]].fillna("").values.tolist() == [
        ["gnp-ig", "gnp", ""], ["pf-sis-10-replay", "pf", "sis"]]
    assert not set(OLD_NAMES) & set(loaded)


def paired_records(ap: np.ndarray, scored: bool = True) -> pd.DataFrame:
    """Per-object records of one point scored at step 5 only, with the given APs (NaN: none)."""
    return pd.DataFrame({"object_id": [f"o{i}" for i in range(len(ap))], "step": 5, "scored": scored,
                         "ap": ap})


def test_parity_pairs_each_replaying_filter_with_the_gnp_object_by_object():
    rng = np.random.default_rng(3)
    gnp_ap = rng.uniform(0.3, 1.0, 60)
    pf_ap = np.clip(gnp_ap + rng.normal(0.05, 0.02, 60), 0, 1)
    gnp_ap[0] = np.nan  # an object without a stable evaluation grasp: left out of every pair
    gnp, replay = Point("gnp", "ig"), Point("pf", "ig", 100, "ibis", replay=True)
    own = Point("pf", "random", 100, "ibis")  # chose its own grasps: nothing to pair with
    results = {("boxes", gnp): paired_records(gnp_ap), ("boxes", replay): paired_records(pf_ap),
               ("boxes", own): paired_records(pf_ap)}
    table = parity_table(results, gnp, n_boot=500)
    assert list(table.columns) == list(PARITY_COLUMNS)
    assert table[["family", "gnp", "pf", "step", "objects"]].values.tolist() == [
        ["boxes", "gnp-ig", "pf-ibis-100-replay", 5, 59]]
    row = table.iloc[0]
    a, b = gnp_ap[1:], pf_ap[1:]
    assert row["median_gap"] == pytest.approx(np.median(a) - np.median(b))
    assert row["mean_gap"] == pytest.approx(np.mean(a - b))
    assert row["mean_gap_lo"] < row["mean_gap"] < row["mean_gap_hi"] < 0, "a consistent gap excludes 0"
    assert row["mean_gap_hi"] - row["mean_gap_lo"] < row["median_gap_hi"] - row["median_gap_lo"], (
        "pairing removes the spread between objects that the difference of medians keeps")
    pd.testing.assert_frame_equal(parity_table(results, gnp, n_boot=500), table)
    assert parity_table({("boxes", gnp): paired_records(gnp_ap)}, gnp).empty


def test_parity_intervals_cover_the_true_gap_about_as_often_as_they_say():
    rng = np.random.default_rng(0)
    covered = 0
    for _ in range(200):
        gnp_ap = rng.uniform(0, 1, 40)
        gaps = bootstrap_gaps(gnp_ap, gnp_ap - rng.normal(0.02, 0.1, 40), 400, rng)
        covered += gaps["mean_gap_lo"] <= 0.02 <= gaps["mean_gap_hi"]
    assert 0.88 <= covered / 200 <= 0.99
