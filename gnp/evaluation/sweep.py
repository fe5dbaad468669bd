"""The sweep: which points exist, its identity, where finished points live, and its tables.

A point is a `Point`; its per-object records are saved as `points/<family>--<key>.parquet`
(atomic), so an interrupted sweep reruns only the points that are missing. A point may run as
object shards, merged when all are done (so a slow point keeps every worker busy). PF points and
the front's GNP points that replay the GNP's grasps wait for the GNP IG point of the same family.
Free of torch and the models (the records are aggregated where the tables are made), so that a
rerun finds a finished sweep without loading either.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import TYPE_CHECKING

import pandas as pd

from gnp.atomic import open_atomic
from gnp.config import Config
from gnp.evaluation.names import STEP_METRICS, Point, current_names

if TYPE_CHECKING:
    from gnp.models.registry import FamilyModels

REPLAY_SOURCE = Point("gnp", "ig")
Shard = tuple[int, int]
"""(k, n): the k-th of a point's n object shards."""
WHOLE: Shard = (0, 1)
DONE_FILE = "sweep.json"
"""Written when a sweep has finished: a rerun returns it and does nothing else."""
PARENT_FILE = "parent_run_id"
"""The id of the sweep's MLflow parent run."""
DEMO_FILE = "fig10_demo.csv"


def front_points(cfg: Config) -> list[Point]:
    """The front's GNPs that replay the GNP's IG grasps (`gnp.evaluation.front`): the one-pass
    posterior, unless the sweep's own GNP is one-pass already, then each K of
    `front_importance_samples`; none without any K."""
    ev = cfg.evaluation
    if not ev.front_importance_samples:
        return []
    one_pass = ev.gnp_importance_samples == 0 and ev.gnp_refine_steps == 0
    ks = ([] if one_pass else [0]) + sorted(ev.front_importance_samples)
    return [Point("gnp", "ig", replay=True, importance_samples=k) for k in ks]


def points(cfg: Config) -> list[Point]:
    """GNP points for each strategy, the front's replaying GNPs, then PF points for each
    algorithm, particle count and source."""
    ev = cfg.evaluation
    out = [Point("gnp", s) for s in ev.strategies]
    front = front_points(cfg)
    if ("replay" in ev.pf_sources or front) and REPLAY_SOURCE not in out:
        out.append(REPLAY_SOURCE)
    out += front
    for pf_algorithm in ev.pf_algorithms:
        for n in ev.particle_counts:
            for source in ev.pf_sources:
                replay = source == "replay"
                out.append(Point("pf", "ig" if replay else source, n, pf_algorithm, replay))
    return out


def sweep_id(cfg: Config, models: dict[str, FamilyModels]) -> str:
    """Identity of a sweep: the config and the exact model weights of every family (as the
    bundle files' digests where every family has one, so that older sweeps keep their IDs)."""
    legacy = all(m.bundle_sha256 for m in models.values())
    weights = ",".join(f"{fam}={m.bundle_sha256 if legacy else m.digest}" for fam, m in sorted(models.items()))
    return hashlib.sha256(f"{cfg.hash()}:{weights}".encode()).hexdigest()[:16]


def sweep_params(cfg: Config) -> dict[str, str]:
    """The params of a sweep's parent run: what the evaluation of every point shares."""
    ev = cfg.evaluation
    return {"seed": str(cfg.seed), "n_steps": str(ev.n_steps), "steps": ",".join(map(str, ev.steps)),
            "max_objects": str(ev.max_objects), "pool_size": str(ev.pool_size),
            "gnp_samples": str(ev.gnp_samples), "gnp_refine_steps": str(ev.gnp_refine_steps),
            "gnp_importance_samples": str(ev.gnp_importance_samples),
            "gnp_information_gain": ev.gnp_information_gain,
            "front_importance_samples": ",".join(map(str, ev.front_importance_samples))}


def references_name(family: str) -> str:
    """The sweep folder's table of one family's per-object reference APs."""
    return f"references-{family}.csv"


class SweepStore:
    """Finished points of one sweep on disk: records and acquired grasps per point and family.

    A point evaluated in `n` shards (`gnp.evaluation.runner.run`'s `shard`) keeps each shard's
    files under `<key>.shard-<k>-of-<n>` until `merge` joins them into the point's own.
    """

    def __init__(self, root: Path):
        self.root = Path(root)
        (self.root / "points").mkdir(parents=True, exist_ok=True)

    def _path(self, family: str, point: Point, suffix: str, shard: Shard = WHOLE) -> Path:
        part = "" if shard == WHOLE else f".shard-{shard[0]}-of-{shard[1]}"
        return self.root / "points" / f"{family}--{point.key}{part}{suffix}"

    def done(self, family: str, point: Point, shard: Shard = WHOLE) -> bool:
        """The point is finished, or, for a shard, that shard is (or the whole point)."""
        def finished(part: Shard) -> bool:
            return self._path(family, point, ".parquet", part).is_file() and \
                self._path(family, point, ".acquired.json", part).is_file()
        return finished(WHOLE) or finished(shard)

    def save(self, family: str, point: Point, records: pd.DataFrame, acquired: dict,
             shard: Shard = WHOLE) -> None:
        """Write the acquired grasps, then the records: records present means the point is done."""
        for suffix, write in ((".acquired.json", lambda f: json.dump(acquired, f)),
                              (".parquet", lambda f: records.to_parquet(f, index=False))):
            with open_atomic(self._path(family, point, suffix, shard),
                             "wb" if suffix == ".parquet" else "w") as f:
                write(f)

    def load(self, family: str, point: Point, shard: Shard = WHOLE) -> tuple[pd.DataFrame, dict]:
        records = pd.read_parquet(self._path(family, point, ".parquet", shard))
        acquired = json.loads(self._path(family, point, ".acquired.json", shard).read_text())
        return records, acquired

    def save_times(self, family: str, point: Point, start: float, end: float, shard: Shard = WHOLE) -> None:
        """When the point's evaluation ran (Unix seconds): its evaluate runs' start and end."""
        with open_atomic(self._path(family, point, ".times.json", shard)) as f:
            json.dump({"start": start, "end": end}, f)

    def times(self, family: str, point: Point, shard: Shard = WHOLE) -> tuple[float, float] | None:
        path = self._path(family, point, ".times.json", shard)
        if not path.is_file():
            return None
        t = json.loads(path.read_text())
        return t["start"], t["end"]

    def merge(self, family: str, point: Point, n: int) -> None:
        """Join the point's `n` finished shards into its own files, objects in test-set order
        (shard k held objects k, k + n, ...), from the first shard's start to the last one's end;
        then remove the shards. A point already whole is left as it is."""
        if self.done(family, point):
            return
        shards = [(k, n) for k in range(n)]
        missing = [k for k, _ in shards if not self.done(family, point, (k, n))]
        if missing:
            raise FileNotFoundError(f"sweep {self.root}: {family} {point.key} lacks shards {missing} of {n}")
        frames, place, acquired = [], {}, {}
        for k, _ in shards:
            records, grasps = self.load(family, point, (k, n))
            frames.append(records)
            place |= {object_id: k + j * n for j, object_id in enumerate(grasps)}
            acquired |= grasps
        records = pd.concat([f for f in frames if len(f)] or frames[:1], ignore_index=True)
        records = records.iloc[records["object_id"].map(place).argsort(kind="stable")].reset_index(drop=True)
        acquired = {object_id: acquired[object_id] for object_id in sorted(acquired, key=place.get)}
        spans = [t for k, _ in shards if (t := self.times(family, point, (k, n))) is not None]
        if spans:
            self.save_times(family, point, min(s for s, _ in spans), max(e for _, e in spans))
        self.save(family, point, records, acquired)
        for k, _ in shards:
            for suffix in (".parquet", ".acquired.json", ".times.json"):
                self._path(family, point, suffix, (k, n)).unlink(missing_ok=True)

    def path(self, family: str, point: Point) -> Path:
        return self._path(family, point, ".parquet")

    def write_table(self, name: str, table: pd.DataFrame) -> Path:
        """A table of the whole sweep (`step_metrics.csv`, ...) as CSV in its folder, atomically."""
        final = self.root / name
        with open_atomic(final) as f:
            table.to_csv(f, index=False)
        return final

    def read_table(self, name: str) -> pd.DataFrame | None:
        """A table `write_table` wrote (by an older sweep: under the current names, `current_names`),
        or None when it is not there (yet)."""
        path = self.root / name
        return current_names(pd.read_csv(path)) if path.is_file() else None


def metrics_table(results: dict[tuple[str, Point], pd.DataFrame], planners: tuple[str, ...]) -> pd.DataFrame:
    """Step metrics of every (family, point, planner), with the point's params as columns."""
    from gnp.evaluation.runner import aggregate

    frames = []
    for (family, point), records in results.items():
        for planner in planners:
            m = aggregate(records, planner)
            m["family"], m["key"], m["planner"] = family, point.key, planner
            m["belief"], m["strategy"], m["n_particles"] = point.belief, point.strategy, point.n_particles
            m["pf_algorithm"], m["replay"] = point.pf_algorithm, point.replay
            frames.append(m)
    return pd.concat(frames, ignore_index=True)


def run_metrics(metrics: pd.DataFrame, family: str, key: str, planner: str) -> list[tuple[str, float, int]]:
    """(metric, value, step) of one `evaluate` run from `metrics_table`, undefined values left out."""
    rows = metrics[(metrics["family"] == family) & (metrics["key"] == key)
                   & (metrics["planner"] == planner)]
    return [(m, float(r[m]), int(r["step"])) for _, r in rows.iterrows() for m in STEP_METRICS
            if pd.notna(r[m])]


def timing_table(results: dict[tuple[str, Point], pd.DataFrame]) -> pd.DataFrame:
    """Mean ± std of one belief update (wall and CPU) per point, over every update made."""
    rows = []
    for (family, point), records in results.items():
        r = records.dropna(subset=["update_wall_s"])
        rows.append({"family": family, "key": point.key, "belief": point.belief,
                     "n_particles": point.n_particles, "pf_algorithm": point.pf_algorithm,
                     "updates": len(r),
                     "update_wall_mean": r["update_wall_s"].mean(), "update_wall_std": r["update_wall_s"].std(),
                     "update_cpu_mean": r["update_cpu_s"].mean(), "update_cpu_std": r["update_cpu_s"].std()})
    return pd.DataFrame(rows)


def figure_note(results: dict[tuple[str, Point], pd.DataFrame], steps: tuple[int, ...]) -> str:
    """What the sweep's figures average over, for their subtitles."""
    objects = next(iter(results.values()))["object_id"].nunique()
    return f"{objects} test objects per family; scored at steps {','.join(map(str, steps))}"
