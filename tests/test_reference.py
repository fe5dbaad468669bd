"""Reference APs of a sweep (`gnp.evaluation.reference`) on the tiny pipeline's test objects."""

from __future__ import annotations

import pytest
import torch
from sklearn.metrics import average_precision_score

from gnp.data.dataset import GraspDataset
from gnp.evaluation.reference import REFERENCES, reference_ap, summary
from gnp.evaluation.runner import prepare
from gnp.models.registry import load_pair


@pytest.fixture(scope="module")
def tiny(tiny_pipeline):
    root = tiny_pipeline.work / tiny_pipeline.report["dataset"]
    gnp, observation = load_pair(tiny_pipeline.report["models"]["boxes"], tiny_pipeline.tracking_uri)
    return root, observation, prepare(root, gnp, observation, None, ("boxes",))


def test_references_use_each_objects_own_dynamics_and_forces(tiny):
    root, observation, tests = tiny
    refs = reference_ap(observation, tests, "boxes")
    expected = [oid for oid, obj in zip(tests.object_ids, tests.pf, strict=True) if obj.eval_labels.any()]
    assert expected and list(refs["object_id"]) == expected and set(refs["family"]) == {"boxes"}
    evals = GraspDataset(root, "test", ("eval",), ("boxes",))
    for i, row in enumerate(evals.objects.itertuples()):
        if row.object_id not in expected:
            continue
        ref = refs[refs["object_id"] == row.object_id].iloc[0]
        item = evals[i]
        labels = item["labels"].numpy()
        with torch.no_grad():
            emb = observation.embed(item["object_cloud"][None], item["grasps"][None], item["local"][None])
            p = observation.logits(emb, item["dynamics"][None, None]).sigmoid()[0, 0].numpy()
        assert ref["ap_oracle"] == pytest.approx(average_precision_score(labels, p), abs=1e-6)
        assert ref["ap_force"] == pytest.approx(average_precision_score(labels, item["forces"].numpy()))
    assert ((refs[list(REFERENCES)] >= 0) & (refs[list(REFERENCES)] <= 1)).all().all()
    stats = summary(refs)
    assert stats["boxes.ap_oracle_median"] == pytest.approx(refs["ap_oracle"].median())
    assert {f"boxes.{r}_{q}" for r in REFERENCES for q in ("median", "q25", "q75")} == set(stats)

