"""The front of a sweep (`gnp.evaluation.front`, docs/design.md §8): its points and their keys, the
GNP belief factory, the table from hand-computable records, its figure and report table, and the
config field that asks for it."""

from __future__ import annotations

import json

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest
from inference_toys import ToyGNP

from gnp.analysis.figures import FRONT_FIGURE, fig5_front, sweep_figures
from gnp.analysis.tables import front_summary
from gnp.config import Config, ConfigError, EvaluationConfig
from gnp.evaluation.beliefs import ONE_PASS, belief_params, front_options, gnp_belief
from gnp.evaluation.front import BENCH_FILE, front_steps, front_table, reference_point, steps_of
from gnp.evaluation.names import point_params, sweep_gnp
from gnp.evaluation.runner import Point
from gnp.evaluation.sweep import REPLAY_SOURCE, points

CONFIG = {"name": "front", "families": [{"name": "boxes", "train_geometries": 2, "test_geometries": 2}],
          "evaluation": {"particle_counts": [100, 10000], "pf_sources": ["replay"]}}


def config(**evaluation) -> Config:
    return Config.model_validate(CONFIG | {"evaluation": CONFIG["evaluation"] | evaluation})


def front_point(k: int) -> Point:
    return Point("gnp", "ig", replay=True, importance_samples=k)


def test_the_front_asks_for_no_point_and_no_new_hash_by_default():
    assert config().hash() == config(front_importance_samples=[]).hash() == "b94b3e6a278682c3", \
        "the hashes and sweep IDs of every config from before the front"
    assert config(front_importance_samples=[32]).hash() != config().hash()
    assert not [p for p in points(config()) if p.belief == "gnp" and p.replay]


@pytest.mark.parametrize("bad", [[0], [32, -1], [32, 32]])
def test_a_bad_front_importance_samples_is_refused_naming_the_field(bad, tmp_path):
    with pytest.raises(ValueError, match="front_importance_samples"):
        config(front_importance_samples=bad)
    path = tmp_path / "bad.yaml"
    path.write_text(f"name: bad\nfamilies: [{{name: boxes, train_geometries: 1, test_geometries: 1}}]\n"
                    f"evaluation: {{front_importance_samples: {bad}}}\n")
    from gnp.config import load_config

    with pytest.raises(ConfigError, match=r"bad.yaml.*\n.*front_importance_samples"):
        load_config(path)


def test_front_points_replay_the_gnps_grasps_under_their_own_keys():
    assert front_point(512).key == "gnp-is512-replay" and front_point(0).key == "gnp-is0-replay"
    assert Point("gnp", "ig").key == "gnp-ig", "the sweep's own GNP keeps its key"
    for bad in ({"replay": True}, {"importance_samples": 32}, {"strategy": "random", "replay": True,
                                                                "importance_samples": 32}):
        with pytest.raises(ValueError, match="replay"):
            Point("gnp", bad.pop("strategy", "ig"), **bad)
    with pytest.raises(ValueError, match="importance_samples"):
        Point("pf", "ig", 10, replay=True, importance_samples=0)
    one_pass = [p.key for p in points(config(strategies=["random"], front_importance_samples=[512, 32]))]
    assert one_pass[:4] == ["gnp-random", "gnp-ig", "gnp-is32-replay", "gnp-is512-replay"], \
        "the sweep's GNP is one-pass already: no gnp-is0-replay"
    assert one_pass[4:] == [f"pf-{a}-{n}-replay" for a in ("sis", "ibis") for n in (100, 10000)]
    weighted = config(gnp_importance_samples=2048, gnp_information_gain="weighted", pf_sources=["ig"],
                      front_importance_samples=[32])
    assert [p.key for p in points(weighted) if p.belief == "gnp"] == [
        "gnp-random", "gnp-ig", "gnp-is0-replay", "gnp-is32-replay"], "replaying needs gnp-ig"
    assert point_params("boxes", front_point(32), "mc")["importance_samples"] == "32"
    assert "importance_samples" not in point_params("boxes", REPLAY_SOURCE, "mc")


def test_one_factory_builds_the_gnp_belief_from_the_config():
    evaluation = EvaluationConfig(gnp_samples=8, gnp_refine_steps=2, gnp_importance_samples=16,
                                  gnp_information_gain="weighted")
    model = ToyGNP().eval()
    belief = gnp_belief(evaluation, model, seed=3)
    assert (belief.n_samples, belief.refine_steps, belief.importance_samples, belief.information_gain,
            belief.seed) == (8, 2, 16, "weighted", 3)
    one_pass = gnp_belief(evaluation, model, **ONE_PASS)
    assert (one_pass.n_samples, one_pass.refine_steps, one_pass.importance_samples,
            one_pass.information_gain) == (8, 0, 0, "encoder")
    assert front_options(0) == ONE_PASS
    assert front_options(64) == {"refine_steps": 0, "importance_samples": 64, "information_gain": "weighted"}
    assert gnp_belief(evaluation, model, method="mean").method == "mean", "any AmortizedBelief option"
    sweep_gnp_params = belief_params(evaluation, None)
    assert sweep_gnp_params == {"gnp_samples": "8", "gnp_refine_steps": "2", "gnp_importance_samples": "16",
                                "gnp_information_gain": "weighted"}, "what gnp_belief built above"
    assert belief_params(evaluation, 0) == {"gnp_samples": "8", "gnp_refine_steps": "0",
                                            "gnp_importance_samples": "0", "gnp_information_gain": "encoder"}
    assert len({tuple(belief_params(evaluation, k).items()) for k in (None, 0, 32, 64)}) == 4, \
        "two different GNP beliefs never log the same params"


def records(ap: dict[int, list[float]]) -> pd.DataFrame:
    """Per-object records of one point: objects o0, o1, ... with these APs at each scored step
    (NaN: no stable evaluation grasp), and an unscored step 1."""
    rows = [{"object_id": f"o{i}", "step": step, "scored": True, "ap": a}
            for step, aps in ap.items() for i, a in enumerate(aps)]
    rows += [{"object_id": f"o{i}", "step": 1, "scored": False, "ap": np.nan} for i in range(len(ap[2]))]
    return pd.DataFrame(rows)


REFERENCE_AP = {2: [0.5, 0.6, 0.7, np.nan], 5: [0.6, 0.7, 0.8, np.nan], 10: [0.7, 0.8, 0.9, np.nan]}


def shifted(by: list[float]) -> dict[int, list[float]]:
    return {step: [a + d for a, d in zip(aps, [*by, 0.0], strict=True)] for step, aps in REFERENCE_AP.items()}


def timing(update_ms: float, ig_ms: float) -> dict:
    return {"update": {"cpu_mean": update_ms / 1e3}, "ig": {"cpu_mean": ig_ms / 1e3}}


BENCH = {"boxes": {"gnp_sweep": timing(2.0, 10.0), "gnp": timing(1.0, 9.0),
                   "gnp_importance_weighted_ig": {"32": timing(3.0, 12.0)},
                   "pf": {"ibis": {"100": timing(5.0, 6.0), "10000": timing(80.0, 40.0)},
                          "sis": {"10000": timing(20.0, 30.0)}}}}


def sweep_results() -> dict[tuple[str, Point], pd.DataFrame]:
    """A sweep whose GNP (K = 2048) chose the grasps; the one-pass GNP, K = 32 and three filters
    replayed them. Against IBIS 10,000 the GNP is 0.1 ahead on every object, K = 32 by 0, 0.1
    and 0.2, the other filters 0.1 behind; o3 has no AP."""
    return {("boxes", REPLAY_SOURCE): records(shifted([0.1, 0.1, 0.1])),
            ("boxes", front_point(0)): records(shifted([0.0, 0.0, 0.0])),
            ("boxes", front_point(32)): records(shifted([0.0, 0.1, 0.2])),
            ("boxes", Point("pf", "ig", 10000, "ibis", replay=True)): records(REFERENCE_AP),
            ("boxes", Point("pf", "ig", 100, "ibis", replay=True)): records(shifted([-0.1, -0.1, -0.1])),
            ("boxes", Point("pf", "ig", 10000, "sis", replay=True)): records(shifted([-0.1, -0.1, -0.1])),
            ("boxes", Point("pf", "random", 10000, "ibis")): records(REFERENCE_AP),
            ("boxes", Point("gnp", "random")): records(REFERENCE_AP)}


def test_the_front_pairs_every_belief_with_the_largest_ibis_object_by_object():
    evaluation = EvaluationConfig(gnp_importance_samples=2048, gnp_information_gain="weighted")
    front = front_table(sweep_results(), BENCH, REPLAY_SOURCE, evaluation, n_boot=200)
    assert front["belief"].tolist() == [
        "gnp-ig", "gnp-is0-replay", "gnp-is32-replay", "pf-ibis-100-replay", "pf-ibis-10000-replay",
        "pf-sis-10000-replay"], "points that chose their own grasps are not on the front"
    assert front["kind"].tolist() == ["gnp", "gnp-one-pass", "gnp-importance", "pf", "pf", "pf"]
    assert front["importance_samples"].tolist()[:3] == [2048, 0, 32]
    assert front["n_particles"].tolist()[3:] == [100, 10000, 10000]
    assert front["update_cpu_ms"].tolist() == pytest.approx([2.0, 1.0, 3.0, 5.0, 80.0, 20.0])
    assert front["ig_cpu_ms"].tolist() == pytest.approx([10.0, 9.0, 12.0, 6.0, 40.0, 30.0])
    assert steps_of(front) == [2, 5, 10], "25 was not scored"
    rows = front.set_index("belief")
    assert rows.loc["gnp-ig", ["ap_median_2", "ap_median_5", "ap_median_10"]].tolist() == pytest.approx(
        [0.7, 0.8, 0.9])
    assert rows.loc["pf-ibis-100-replay", "ap_median_10"] == pytest.approx(0.7)
    for belief, gap in (("gnp-ig", 0.1), ("gnp-is0-replay", 0.0), ("pf-ibis-10000-replay", 0.0),
                        ("pf-sis-10000-replay", -0.1)):
        for step in (2, 5, 10):  # the same gap on every object: the interval is that gap
            assert rows.loc[belief, [f"mean_gap_{step}", f"mean_gap_{step}_lo", f"mean_gap_{step}_hi"]].tolist() \
                == pytest.approx([gap] * 3), (belief, step)
    spread = rows.loc["gnp-is32-replay", ["mean_gap_5", "mean_gap_5_lo", "mean_gap_5_hi"]].tolist()
    assert spread[0] == pytest.approx(0.1) and 0.0 <= spread[1] < 0.1 < spread[2] <= 0.2
    assert set(front["reference"]) == {"pf-ibis-10000-replay"} and set(front["objects"]) == {3}
    pd.testing.assert_frame_equal(front_table(sweep_results(), BENCH, REPLAY_SOURCE, evaluation, n_boot=200),
                                  front)


def test_without_ibis_or_timings_the_front_says_what_it_paired_with():
    results = {key: r for key, r in sweep_results().items() if key[1].pf_algorithm != "ibis"
               or key[1].belief == "gnp"}
    front = front_table(results, None, REPLAY_SOURCE, EvaluationConfig())
    assert set(front["reference"]) == {"pf-sis-10000-replay"}, "the largest filter replaying the grasps"
    assert front["update_cpu_ms"].isna().all() and front.iloc[0]["importance_samples"] == 0
    assert front.set_index("belief").loc["gnp-ig", "mean_gap_10"] == pytest.approx(0.2)
    alone = front_table({("boxes", REPLAY_SOURCE): records(REFERENCE_AP)}, None, REPLAY_SOURCE,
                        EvaluationConfig())
    assert alone["reference"].tolist() == [""] and alone["mean_gap_5"].isna().all()
    assert front_table({("boxes", Point("gnp", "random")): records(REFERENCE_AP)}, None, REPLAY_SOURCE,
                       EvaluationConfig()).empty
    assert reference_point([REPLAY_SOURCE]) is None


def test_the_front_takes_the_steps_the_sweep_scored():
    at = {s: [0.5] for s in (0, 1, 3)}
    assert front_steps({("boxes", REPLAY_SOURCE): records({2: [0.5], 5: [0.5], 25: [0.5]})}) == [2, 5, 25]
    scored = records(at | {2: [0.5]}).query("step != 2")
    assert front_steps({("boxes", REPLAY_SOURCE): scored}) == [3], "none of 2, 5, 10, 25: the last step"


def test_the_front_figure_has_a_labelled_marker_per_belief_on_a_log_axis():
    front = front_table(sweep_results(), BENCH, REPLAY_SOURCE,
                        EvaluationConfig(gnp_importance_samples=2048, gnp_information_gain="weighted"), n_boot=50)
    fig = fig5_front(front, "3 test objects")
    assert [ax.get_title() for ax in fig.axes] == ["boxes: after 5 grasps", "boxes: after 10 grasps"]
    for ax in fig.axes:
        assert ax.get_xscale() == "log"
        assert sum(len(c.get_offsets()) for c in ax.collections) == len(front)
        assert [t.get_text() for t in ax.texts] == ["GNP K=2048", "one-pass", "K=32", "sis 10000", "ibis 100",
                                                    "ibis 10000"]
    plt.close(fig)
    empty = fig5_front(front.iloc[:0])
    assert len(empty.axes) == 2 and not any(ax.collections for ax in empty.axes)
    plt.close(empty)
    metrics = pd.DataFrame({"family": ["boxes"], "key": ["gnp-ig"], "belief": ["gnp"], "strategy": ["ig"],
                            "planner": ["mc"], "step": [0], "ap_median": [0.5]})
    assert not sweep_gnp(metrics.assign(key="gnp-is32-replay")).any() and sweep_gnp(metrics).all()


def test_the_front_reads_as_a_table():
    front = front_table(sweep_results(), BENCH, REPLAY_SOURCE, EvaluationConfig(), n_boot=50)
    table = front_summary(front)
    assert table.columns.tolist() == ["family", "belief", "point", "update CPU ms", "IG CPU ms", "AP @2",
                                      "gap @2", "AP @5", "gap @5", "AP @10", "gap @10", "reference", "objects"]
    first = table.iloc[0]
    assert (first["belief"], first["update CPU ms"], first["gap @5"]) == ("GNP", "2", "+0.100 [+0.100, +0.100]")
    assert front_summary(front.assign(update_cpu_ms=np.nan))["update CPU ms"].eq("").all()


def test_every_sweeps_figures_include_the_front_when_it_is_given():
    metrics = pd.DataFrame([{"family": "boxes", "key": key, "belief": belief, "strategy": "ig", "planner": "mc",
                             "step": s, "n_particles": n, "pf_algorithm": "ibis", "replay": replay,
                             "ap_median": 0.5, "ap_q25": 0.4, "ap_q75": 0.6, "success_f20": 0.5,
                             "success_f10": 0.5, "minforce_success": 0.5, "minforce_regret": 0.1}
                            for key, belief, n, replay in (("gnp-ig", "gnp", 0, False),
                                                           ("pf-ibis-10-replay", "pf", 10, True))
                            for s in (0, 5)])
    timings = pd.DataFrame({"key": ["gnp-ig"], "belief": ["gnp"], "n_particles": [0], "pf_algorithm": ["ibis"],
                            "update_cpu_mean": [0.001], "update_cpu_std": [0.0001]})
    front = front_table(sweep_results(), BENCH, REPLAY_SOURCE, EvaluationConfig(), n_boot=50)
    figures = sweep_figures(metrics, timings, None, None, front)
    assert list(figures)[-1] == FRONT_FIGURE and len(figures) == 7
    for fig in figures.values():
        plt.close(fig)


def test_retiming_sets_the_earlier_bench_aside_and_keeps_every_one(tmp_path):
    """`gnp sweep --retime` moves `bench.json` to the first free `bench.K.json` before timing
    the front again, so every earlier timing stays; nothing to move gives None."""
    from flows.sweep import set_bench_aside

    assert set_bench_aside(tmp_path) is None
    for k in (1, 2):
        (tmp_path / BENCH_FILE).write_text(f'{{"run": {k}}}')
        assert set_bench_aside(tmp_path) == tmp_path / f"bench.{k}.json"
        assert not (tmp_path / BENCH_FILE).exists()
    assert [json.loads((tmp_path / f"bench.{k}.json").read_text())["run"] for k in (1, 2)] == [1, 2]
