"""Agreement of gnp's labels with the authors' checker on the same grasps (docs/design.md §3).

Reads what the peer harness (`shared/peer-pbrobot`, its README) wrote under a folder PEER_ROOT:
`ours/grasps.json` (grasps per box, with gnp's default labels) and `ours_out/<box>_p2p1.json`
(the authors' checker's labels of them); relabels the grasps with `label.protocol: authors` and
prints, per box, the agreement and Cohen's κ of both gnp protocols with the authors' checker
and the seconds per label of `protocol: authors`, as JSON.

    python -m gnp.bench.authors PEER_ROOT [BOX ...]
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np
from sklearn.metrics import cohen_kappa_score

from gnp.config import LabelConfig
from gnp.objects import Dynamics, make_box
from gnp.sim.grasps import Grasps
from gnp.sim.labeller import Labeller


def box_grasps(case: dict) -> Grasps:
    """The exported grasps of one box (normals are not used by the labeller)."""
    p1, p2 = np.array(case["p1"]), np.array(case["p2"])
    axis = (p2 - p1) / np.linalg.norm(p2 - p1, axis=1, keepdims=True)
    return Grasps(p1, p2, -axis, axis, np.array(case["approach"]), np.array(case["force"]))


def agreement(peer_root: Path, boxes: list[str] | None = None) -> dict[str, dict[str, float]]:
    """Per box: agreement and κ of the default and the authors' protocol with their checker."""
    exported = json.loads((peer_root / "ours" / "grasps.json").read_text())
    out = {}
    for name in boxes or list(exported):
        case = exported[name]
        theirs = np.array(json.loads((peer_root / "ours_out" / f"{name}_p2p1.json").read_text())["labels"])
        with Labeller(LabelConfig(protocol="authors")) as lab:
            lab.load(make_box(name, np.array(case["sides"])),
                     Dynamics(case["mass"], case["friction"], np.array(case["com"])))
            start = time.perf_counter()
            authors = lab.label(box_grasps(case))[0].astype(int)
            seconds = (time.perf_counter() - start) / len(authors)
        default = np.array(case["label_ours"])
        out[name] = {"n": len(theirs), "stable_theirs": float(theirs.mean()),
                     "agree_default": float(np.mean(default == theirs)),
                     "kappa_default": float(cohen_kappa_score(default, theirs)),
                     "agree_authors": float(np.mean(authors == theirs)),
                     "kappa_authors": float(cohen_kappa_score(authors, theirs)),
                     "stable_authors": float(authors.mean()), "s_per_label_authors": seconds,
                     "authors_stable_theirs_unstable": int(((authors == 1) & (theirs == 0)).sum()),
                     "authors_unstable_theirs_stable": int(((authors == 0) & (theirs == 1)).sum())}
        print(json.dumps({name: out[name]}), flush=True)
    return out


if __name__ == "__main__":
    agreement(Path(sys.argv[1]), sys.argv[2:] or None)
