"""The `gnp` command line: generate, train, evaluate, sweep, pipeline, bench."""

from __future__ import annotations

import argparse
import json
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
    else:
        raise SystemExit(f"gnp bench: unknown benchmark {args.what!r}")
    print(json.dumps(result, indent=None if args.json else 2))
    return 0


def _generate(args: argparse.Namespace) -> int:
    from flows.generate import generate

    cfg = load_config(args.config)
    with prefect_server():
        generate(cfg, out=args.out, workers=args.workers, tracking_uri=args.tracking_uri)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="gnp", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    bench = sub.add_parser("bench", help="benchmarks, printed as JSON")
    bench.add_argument("what", choices=["sim"])
    bench.add_argument("--json", action="store_true", help="one line of JSON")
    bench.add_argument("--grasps", type=int, default=500, help="grasps per family")
    bench.add_argument("--families", nargs="+", default=["boxes", "shapenet_style"])
    bench.add_argument("--seed", type=int, default=0)
    bench.add_argument("--workers", type=int, default=2)
    bench.set_defaults(func=_bench)

    gen = sub.add_parser("generate", help="generate (or resume) the dataset of a config")
    gen.add_argument("config", type=Path)
    gen.add_argument("--out", type=Path, default=None, help="dataset folder (default data/NAME-HASH)")
    gen.add_argument("--workers", type=int, default=None, help="processes (default: the config's)")
    gen.add_argument("--tracking-uri", default=None, help="MLflow store (default sqlite:///mlflow.db)")
    gen.set_defaults(func=_generate)
    return parser


def main(argv: list[str] | None = None) -> int:
    configure_environment()
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ConfigError, DatasetError) as e:
        print(f"gnp: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
