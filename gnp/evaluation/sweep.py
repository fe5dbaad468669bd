"""The sweep: which points exist, where finished points live, and the tables figures need.

A point is a `Method`; its per-object records are saved as `points/<key>.parquet` (atomic), so
an interrupted sweep reruns only the points that are missing. PF points that replay the GNP's
grasps wait for the GNP IG point of the same family.
"""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from gnp.atomic import open_atomic
from gnp.config import Config
from gnp.evaluation.runner import Method, aggregate

REPLAY_SOURCE = Method("gnp", "ig")


def points(cfg: Config) -> list[Method]:
    """GNP points for each strategy, then PF points for each method, particle count and source."""
    ev = cfg.evaluation
    out = [Method("gnp", s) for s in ev.strategies]
    if "replay" in ev.pf_sources and REPLAY_SOURCE not in out:
        out.append(REPLAY_SOURCE)
    for pf_method in ev.pf_methods:
        for n in ev.particle_counts:
            for source in ev.pf_sources:
                replay = source == "replay"
                out.append(Method("pf", "ig" if replay else source, n, pf_method, replay))
    return out


class SweepStore:
    """Finished points of one sweep on disk: records and acquired grasps per point and family."""

    def __init__(self, root: Path):
        self.root = Path(root)
        (self.root / "points").mkdir(parents=True, exist_ok=True)

    def _path(self, family: str, method: Method, suffix: str) -> Path:
        return self.root / "points" / f"{family}--{method.key}{suffix}"

    def done(self, family: str, method: Method) -> bool:
        return self._path(family, method, ".parquet").is_file() and \
            self._path(family, method, ".acquired.json").is_file()

    def save(self, family: str, method: Method, records: pd.DataFrame, acquired: dict) -> None:
        """Write the acquired grasps, then the records: records present means the point is done."""
        for suffix, write in ((".acquired.json", lambda f: json.dump(acquired, f)),
                              (".parquet", lambda f: records.to_parquet(f, index=False))):
            with open_atomic(self._path(family, method, suffix), "wb" if suffix == ".parquet" else "w") as f:
                write(f)

    def load(self, family: str, method: Method) -> tuple[pd.DataFrame, dict]:
        records = pd.read_parquet(self._path(family, method, ".parquet"))
        acquired = json.loads(self._path(family, method, ".acquired.json").read_text())
        return records, acquired

    def save_times(self, family: str, method: Method, start: float, end: float) -> None:
        """When the point's evaluation ran (Unix seconds): its evaluate runs' start and end."""
        with open_atomic(self._path(family, method, ".times.json")) as f:
            json.dump({"start": start, "end": end}, f)

    def times(self, family: str, method: Method) -> tuple[float, float] | None:
        path = self._path(family, method, ".times.json")
        if not path.is_file():
            return None
        t = json.loads(path.read_text())
        return t["start"], t["end"]

    def path(self, family: str, method: Method) -> Path:
        return self._path(family, method, ".parquet")

    def write_table(self, name: str, table: pd.DataFrame) -> Path:
        """A table of the whole sweep (`step_metrics.csv`, ...) as CSV in its folder, atomically."""
        final = self.root / name
        with open_atomic(final) as f:
            table.to_csv(f, index=False)
        return final


def point_params(family: str, method: Method, planner: str) -> dict[str, str]:
    """docs/design.md §9 params of an evaluation run."""
    return {"method": method.method, "strategy": method.strategy,
            "n_particles": str(method.n_particles), "pf_method": method.pf_method if method.method == "pf" else "",
            "replay": str(method.replay), "planner": planner, "family": family, "point": method.key}


def metrics_table(results: dict[tuple[str, Method], pd.DataFrame], planners: tuple[str, ...]) -> pd.DataFrame:
    """Step metrics of every (family, point, planner), with the point's params as columns."""
    frames = []
    for (family, method), records in results.items():
        for planner in planners:
            m = aggregate(records, planner)
            m["family"], m["key"], m["planner"] = family, method.key, planner
            m["method"], m["strategy"], m["n_particles"] = method.method, method.strategy, method.n_particles
            m["pf_method"], m["replay"] = method.pf_method, method.replay
            frames.append(m)
    return pd.concat(frames, ignore_index=True)


def timing_table(results: dict[tuple[str, Method], pd.DataFrame]) -> pd.DataFrame:
    """Mean ± std of one belief update (wall and CPU) per point, over every update made."""
    rows = []
    for (family, method), records in results.items():
        r = records.dropna(subset=["update_wall_s"])
        rows.append({"family": family, "key": method.key, "method": method.method,
                     "n_particles": method.n_particles, "pf_method": method.pf_method,
                     "updates": len(r),
                     "update_wall_mean": r["update_wall_s"].mean(), "update_wall_std": r["update_wall_s"].std(),
                     "update_cpu_mean": r["update_cpu_s"].mean(), "update_cpu_std": r["update_cpu_s"].std()})
    return pd.DataFrame(rows)
