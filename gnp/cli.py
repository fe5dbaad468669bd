"""The `gnp` command line: generate, train, evaluate, sweep, demo, pipeline, serve, report, bench."""

from __future__ import annotations

import argparse
import json
import logging
import signal
import sys
from pathlib import Path

from gnp.config import ConfigError, load_config
from gnp.data.store import DatasetError
from gnp.runtime import configure_environment, prefect_server


def _bench(args: argparse.Namespace) -> int:
    if args.what == "sim":
        from gnp.bench import sim

        result = sim.run(n_grasps=args.grasps, families=tuple(args.families), seed=args.seed,
                         workers=args.workers)
    elif args.what == "generate":
        from flows import generate_bench

        result = generate_bench.run(args.config or Path("configs/boxes.yaml"),
                                    geometries=args.geometries or generate_bench.GEOMETRIES,
                                    objects_per_chunk=args.objects_per_chunk, repeats=args.repeats)
    elif args.what == "inference":
        from gnp.bench import inference

        if args.dataset is None or args.models is None:
            raise ConfigError("gnp bench inference: --dataset DIR and --models URI|BUNDLE are required")
        evaluation = None if args.config is None else load_config(args.config).evaluation
        result = inference.run_on_dataset(str(args.dataset), str(args.models), n_objects=args.objects,
                                          n_updates=args.updates, seed=args.seed, evaluation=evaluation)
    elif args.what == "family":
        from gnp.evaluation import posterior_family

        if args.dataset is None or args.models is None or args.sweep is None:
            raise ConfigError("gnp bench family: --dataset DIR, --models URI and --sweep DIR are required")
        logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")  # progress, to stderr
        result = posterior_family.family_gaps(args.dataset, str(args.models), args.sweep, args.family,
                                              n_objects=args.objects, n_particles=args.particles,
                                              seed=args.seed)
    elif args.what == "train":
        from gnp.bench import train

        result = train.run(seed=args.seed)
    else:
        raise SystemExit(f"gnp bench: unknown benchmark {args.what!r}")
    print(json.dumps(result, indent=None if args.json else 2))
    return 0


def _generate(args: argparse.Namespace) -> int:
    from gnp.tracking import check_reachable

    cfg = load_config(args.config)
    check_reachable(args.tracking_uri)
    with prefect_server():  # before Prefect is imported (with the flows)
        from flows.generate import generate

        generate(cfg, out=args.out, workers=args.workers, tracking_uri=args.tracking_uri)
    return 0


def _train(args: argparse.Namespace) -> int:
    from gnp.models.datamodule import check_compatible
    from gnp.models.training import summary
    from gnp.tracking import check_reachable

    cfg = load_config(args.config)
    if args.dataset is not None:
        check_compatible(cfg, args.dataset)  # fail at once, before a Prefect server starts
    check_reachable(args.tracking_uri)
    with prefect_server():
        from flows.generate import generate
        from flows.train import train

        root = args.dataset or generate(cfg, tracking_uri=args.tracking_uri)
        results = train(cfg, root, tracking_uri=args.tracking_uri)
    print(summary(results))
    return 0


def _sweep(args: argparse.Namespace) -> int:
    """`gnp sweep` and `gnp evaluate` (the GNP points only): the dataset reused or made; the
    models given by registry URI (`--model`), else trained or reused for the config."""
    from gnp.models import registry
    from gnp.tracking import check_reachable

    cfg = load_config(args.config)
    swept = cfg
    if args.command == "evaluate":  # the sweep's points only: the trainings stay the config's own
        swept = cfg.model_copy(update={"evaluation": cfg.evaluation.model_copy(
            update={"particle_counts": (), "demo": False})})
    uri = check_reachable(args.tracking_uri)
    given = [registry.resolve(u, uri) for u in args.model or ()]  # fail before any work
    with prefect_server():
        from flows.generate import generate
        from flows.pipeline import registered
        from flows.sweep import sweep
        from flows.train import train

        root = args.dataset or generate(cfg, tracking_uri=uri)
        models = {m.family: m for m in given} or registered(train(cfg, root, tracking_uri=uri))
        result = sweep(swept, root, models, tracking_uri=uri, retime=args.retime)
    print(f"\ngnp {args.command} {cfg.name}: done")
    for family, label in result["models"].items():
        print(f"  models   {family}: {label}")
    print(f"  results  {result['sweep_root']}  (figures: {result['sweep_root']}/figures)")
    print(f"  MLflow   parent run {result['parent_run_id']} in {uri}")
    print(f"  browse   .venv/bin/mlflow ui --backend-store-uri {uri}")
    print(f"           then {_ui_address(uri, cfg.name)}")
    return 0


def _demo(args: argparse.Namespace) -> int:
    """`gnp demo`: the Fig. 10 demo of a registered Boxes GNP under each label protocol asked."""
    import pandas as pd

    from gnp.analysis import figures
    from gnp.atomic import open_atomic
    from gnp.evaluation.demo import run_demo
    from gnp.models import registry
    from gnp.tracking import check_reachable

    cfg = load_config(args.config)
    uri = check_reachable(args.tracking_uri)
    models = registry.resolve(args.model or f"models:/gnp-boxes-gnp@{registry.latest_alias(cfg.name)}", uri)
    if models.family != "boxes":
        raise ConfigError(f"--model {args.model!r}: the demo's blocks are boxes, this GNP is {models.family}'s")
    gnp, observation = registry.load_pair(models, uri)
    tables = []
    for protocol in args.protocol:
        print(f"gnp demo {cfg.name}: labelling the blocks' grasps under protocol {protocol!r}", flush=True)
        tables.append(run_demo(cfg, gnp, observation, n_pool=cfg.evaluation.demo_pool, seed=cfg.seed,
                               protocol=protocol))
    table = pd.concat(tables, ignore_index=True)
    out = args.out or Path("runs") / f"{cfg.name}-fig10"
    out.mkdir(parents=True, exist_ok=True)
    with open_atomic(out / "fig10_demo.csv") as f:
        table.to_csv(f, index=False)
    figures.save(figures.fig10_demo(table, f"{cfg.name}, {models.gnp}"), out / "fig10_demo.png")
    print(table.filter(regex="^(block|protocol|stable_fraction|success_|paper_)").to_string(index=False))
    print(f"  results  {out}/fig10_demo.csv, {out}/fig10_demo.png")
    return 0


def _pipeline(args: argparse.Namespace) -> int:
    from gnp.tracking import check_reachable

    cfg = load_config(args.config)
    uri = check_reachable(args.tracking_uri)  # before the Prefect server and any simulation
    with prefect_server():
        from flows.pipeline import pipeline

        report = pipeline(cfg, tracking_uri=uri, workers=args.workers)
    print(f"\ngnp pipeline {cfg.name}: done")
    print(f"  dataset  {report['dataset']}")
    for family, uri_ in report["models"].items():
        print(f"  models   {family}: {uri_} (+ {report['observation_models'][family]})")
    print(f"  sweep    {report['sweep']}  (figures: {report['sweep']}/figures)")
    print(f"  MLflow   experiment {report['experiment']!r} in {report['tracking_uri']}")
    print("open")
    print(f"  figures  {report['sweep']}/figures/fig4_gnp_vs_pf.png (and fig5-9)")
    print(f"  report   .venv/bin/gnp report {report['experiment']}   (one HTML page)")
    print(f"  MLflow   .venv/bin/mlflow ui --backend-store-uri {report['tracking_uri']}")
    print(f"           then {_ui_address(report['tracking_uri'], report['experiment'])}")
    return 0


def _ui_address(uri: str, experiment: str) -> str:
    """Where `mlflow ui` (on its default port) shows experiment `experiment`'s runs table."""
    import mlflow

    from gnp.tracking import ui_address

    found = mlflow.MlflowClient(uri).get_experiment_by_name(experiment)
    return ui_address("http://127.0.0.1:5000", found.experiment_id if found else "")


def _serve(args: argparse.Namespace) -> int:
    """`gnp serve`: the deployments of `flows.serve` on the server of `PREFECT_API_URL`."""
    import os
    import urllib.error
    import urllib.request

    from gnp.tracking import check_reachable

    api = os.environ.get("PREFECT_API_URL")
    if not api:
        raise ConfigError("gnp serve: set PREFECT_API_URL to a running Prefect server's API "
                          "(`prefect server start`, then export PREFECT_API_URL=http://127.0.0.1:4200/api)")
    try:
        with urllib.request.urlopen(f"{api.rstrip('/')}/health", timeout=10) as r:
            r.read()
    except (urllib.error.URLError, OSError) as e:
        raise ConfigError(f"gnp serve: no Prefect server answers at {api} ({e})") from None
    uri = check_reachable(args.tracking_uri)
    from flows.serve import serve

    serve(tracking_uri=uri, workers=args.workers, limit=args.limit)
    return 0


def _report(args: argparse.Namespace) -> int:
    from gnp.analysis.report import write_report
    from gnp.analysis.runs import AnalysisError
    from gnp.tracking import tracking_uri

    try:
        path = write_report(args.experiment, args.out, args.tracking_uri, args.sweep, args.ui)
    except AnalysisError as e:
        print(f"gnp report: error: {e}", file=sys.stderr)
        return 2
    print(f"report of experiment {args.experiment!r}: {path}")
    print(f"  open   file://{path.resolve()}")
    print(f"  links  assume mlflow ui on {args.ui}: .venv/bin/mlflow ui --backend-store-uri "
          f"{tracking_uri(args.tracking_uri)}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="gnp", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    bench = sub.add_parser("bench", help="benchmarks, printed as JSON")
    bench.add_argument("what", choices=["sim", "generate", "train", "inference", "family"])
    bench.add_argument("--dataset", type=Path, default=None, help="dataset folder (bench inference)")
    bench.add_argument("--models", default=None,
                       help="registered GNP (models:/gnp-boxes-gnp@champion) or bundle (bench inference)")
    bench.add_argument("--objects", type=int, default=100, help="test objects (bench inference, family)")
    bench.add_argument("--sweep", type=Path, default=None,
                       help="sweep folder whose IG grasps the filter replays (bench family)")
    bench.add_argument("--family", default="boxes", help="object family (bench family)")
    bench.add_argument("--particles", type=int, default=1000, help="IBIS particles (bench family)")
    bench.add_argument("--updates", type=int, default=25, help="updates per object (bench inference)")
    bench.add_argument("--config", type=Path, default=None,
                       help="config (bench generate; bench inference: its evaluation section's GNP belief)")
    bench.add_argument("--geometries", type=int, default=None,
                       help="geometries (bench generate; default flows.generate_bench.GEOMETRIES)")
    bench.add_argument("--objects-per-chunk", type=int, default=4, help="chunk size (bench generate)")
    bench.add_argument("--repeats", type=int, default=1, help="alternating 1/2-worker runs (bench generate)")
    bench.add_argument("--json", action="store_true", help="one line of JSON")
    bench.add_argument("--grasps", type=int, default=500, help="grasps per family")
    bench.add_argument("--families", nargs="+", default=["boxes", "shapenet_style", "meshes"],
                       help="families (bench sim); meshes = objects shipped with pybullet")
    bench.add_argument("--seed", type=int, default=0)
    bench.add_argument("--workers", type=int, default=2)
    bench.set_defaults(func=_bench)

    gen = sub.add_parser("generate", help="generate (or resume) the dataset of a config")
    gen.add_argument("config", type=Path)
    gen.add_argument("--out", type=Path, default=None, help="dataset folder (default data/NAME-HASH)")
    gen.add_argument("--workers", type=int, default=None, help="processes (default: the config's)")
    gen.add_argument("--tracking-uri", default=None, help="MLflow store (default sqlite:///mlflow.db)")
    gen.set_defaults(func=_generate)

    train = sub.add_parser("train", help="train (or resume) the GNP and the observation model")
    train.add_argument("config", type=Path)
    train.add_argument("--dataset", type=Path, default=None,
                       help="dataset folder (default: generate or reuse the config's)")
    train.add_argument("--tracking-uri", default=None, help="MLflow store (default sqlite:///mlflow.db)")
    train.set_defaults(func=_train)

    for name, help_ in (("sweep", "every sweep point of a config, figures and the Fig. 10 table"),
                        ("evaluate", "the GNP adaptation experiments of a config (no particle filters)")):
        cmd = sub.add_parser(name, help=help_)
        cmd.add_argument("config", type=Path)
        cmd.add_argument("--dataset", type=Path, default=None, help="dataset folder (default: the config's)")
        cmd.add_argument("--model", action="append", default=None, metavar="URI",
                         help="registered GNP to evaluate, e.g. models:/gnp-boxes-gnp/1 or "
                              "models:/gnp-boxes-gnp@champion (its observation model comes with "
                              "it); once per family; default: train or reuse the config's")
        cmd.add_argument("--tracking-uri", default=None, help="MLflow store (default sqlite:///mlflow.db)")
        cmd.add_argument("--retime", action="store_true",
                         help="time the front's beliefs again with this code (the earlier bench.json "
                              "kept as bench.K.json), rewriting the front and figures")
        cmd.set_defaults(func=_sweep)

    demo = sub.add_parser("demo", help="the Fig. 10 demo of a registered Boxes GNP under each label protocol")
    demo.add_argument("config", type=Path, help="config of the GNP (its label, features and evaluation sections)")
    demo.add_argument("--model", default=None, metavar="URI",
                      help="registered Boxes GNP (default models:/gnp-boxes-gnp@NAME-latest)")
    demo.add_argument("--protocol", nargs="+", choices=["gnp", "authors"], default=["gnp", "authors"],
                      help="label protocols of the blocks' grasps (default: both)")
    demo.add_argument("--out", type=Path, default=None, help="folder (default runs/NAME-fig10)")
    demo.add_argument("--tracking-uri", default=None, help="MLflow store (default sqlite:///mlflow.db)")
    demo.set_defaults(func=_demo)

    pipe = sub.add_parser("pipeline", help="generate, train, sweep and plot (the main job)")
    pipe.add_argument("config", type=Path, nargs="?", default=Path("configs/smoke.yaml"))
    pipe.add_argument("--workers", type=int, default=None, help="processes (default: the config's)")
    pipe.add_argument("--tracking-uri", default=None, help="MLflow store (default sqlite:///mlflow.db)")
    pipe.set_defaults(func=_pipeline)

    serve = sub.add_parser("serve", help="serve the pipeline and sweep deployments on a Prefect server")
    serve.add_argument("--workers", type=int, default=None, help="processes (default: each config's)")
    serve.add_argument("--tracking-uri", default=None, help="MLflow store (default sqlite:///mlflow.db)")
    serve.add_argument("--limit", type=int, default=1, help="flow runs at once (default 1)")
    serve.set_defaults(func=_serve)

    report = sub.add_parser("report", help="one self-contained HTML page of an experiment's results")
    report.add_argument("experiment", help="MLflow experiment (the config's name, e.g. smoke)")
    report.add_argument("--out", type=Path, default=Path("runs/reports"),
                        help="folder of EXPERIMENT-report.html (default runs/reports)")
    report.add_argument("--sweep", default=None, help="sweep id or run id (default: the newest finished)")
    report.add_argument("--tracking-uri", default=None, help="MLflow store (default sqlite:///mlflow.db)")
    report.add_argument("--ui", default="http://127.0.0.1:5000", help="mlflow ui address the links point to")
    report.set_defaults(func=_report)
    return parser


def _exit_on_sigterm(signum: int, frame: object) -> None:
    """SIGTERM unwinds like Ctrl-C, so that `finally` blocks stop the Prefect server and the
    worker processes this command started instead of leaving them running."""
    raise SystemExit(128 + signum)


def main(argv: list[str] | None = None) -> int:
    configure_environment()
    args = build_parser().parse_args(argv)
    signal.signal(signal.SIGTERM, _exit_on_sigterm)
    try:
        return args.func(args)
    except (ConfigError, DatasetError) as e:
        print(f"gnp: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
