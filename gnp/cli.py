"""The `gnp` command line: generate, train, evaluate, sweep, pipeline, bench."""

from __future__ import annotations

import argparse
import json
import sys


def _bench(args: argparse.Namespace) -> int:
    if args.what == "sim":
        from gnp.bench import sim

        result = sim.run(n_grasps=args.grasps, families=tuple(args.families), seed=args.seed,
                         workers=args.workers)
    else:
        raise SystemExit(f"gnp bench: unknown benchmark {args.what!r}")
    print(json.dumps(result, indent=None if args.json else 2))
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
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
