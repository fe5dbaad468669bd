"""Reference APs of a sweep (`gnp.evaluation.reference`) on the tiny pipeline's test objects."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from sklearn.metrics import average_precision_score

from gnp.data.dataset import GraspDataset
from gnp.evaluation.reference import CEILINGS, REFERENCES, reference_ap, summary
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
    assert list(refs["object_id"]) == tests.object_ids and set(refs["family"]) == {"boxes"}
    stable = [oid for oid, obj in zip(tests.object_ids, tests.pf, strict=True) if obj.eval_labels.any()]
    assert stable and refs.dropna(subset=list(REFERENCES))["object_id"].tolist() == stable
    evals = GraspDataset(root, "test", ("eval",), ("boxes",))
    for i, row in enumerate(evals.objects.itertuples()):
        ref = refs[refs["object_id"] == row.object_id].iloc[0]
        item = evals[i]
        labels, forces = item["labels"].numpy(), item["forces"].numpy()
        for name, limit in CEILINGS.items():
            under = forces <= limit
            if under.any():
                assert ref[name] == float(labels[under].any()), name
            else:
                assert np.isnan(ref[name]), name
        if row.object_id not in stable:
            continue
        with torch.no_grad():
            emb = observation.embed(item["object_cloud"][None], item["grasps"][None], item["local"][None])
            p = observation.logits(emb, item["dynamics"][None, None]).sigmoid()[0, 0].numpy()
        assert ref["ap_oracle"] == pytest.approx(average_precision_score(labels, p), abs=1e-6)
        assert ref["ap_force"] == pytest.approx(average_precision_score(labels, item["forces"].numpy()))
    aps = refs.dropna(subset=list(REFERENCES))[list(REFERENCES)]
    assert ((aps >= 0) & (aps <= 1)).all().all()
    stats = summary(refs)
    assert stats["boxes.ap_oracle_median"] == pytest.approx(refs["ap_oracle"].median())
    assert stats["boxes.reachable_f20_mean"] == pytest.approx(refs["reachable_f20"].mean())
    assert {f"boxes.{r}_{q}" for r in REFERENCES for q in ("median", "q25", "q75")} | {
        f"boxes.{c}_mean" for c in CEILINGS if refs[c].notna().any()} == set(stats)

