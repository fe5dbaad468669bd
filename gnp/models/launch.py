"""One rank of a multi-device training: `python -m gnp.models.launch OUT/launch.json`.

`gnp.models.training.train` starts this command once per device, with the rank in `LOCAL_RANK`
and the rendezvous in `MASTER_ADDR`/`MASTER_PORT` (so Lightning starts no processes itself).
Only rank 0 logs to the MLflow run and writes `finished.json`.
"""

from __future__ import annotations

import sys
from pathlib import Path

from gnp.runtime import configure_environment


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print("usage: python -m gnp.models.launch OUT/launch.json", file=sys.stderr)
        return 2
    configure_environment()
    from gnp.models.training import fit_rank

    fit_rank(Path(args[0]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
