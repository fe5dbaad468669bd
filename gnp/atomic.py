"""Atomic outputs: write into a hidden temporary sibling, then rename it into place.

A reader never sees a half-written file or folder, and a killed writer leaves only a `.NAME.*`
temporary behind. Temporaries are created private (0600 / 0700); `publish` gives the result the
permissions a plain `open` or `mkdir` would have had under the process umask, so that datasets,
models and sweep records stay readable by the colleagues and cluster workers who share them.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def publish(tmp: Path, final: Path) -> None:
    """Rename the temporary file or folder `tmp` to `final`, with umask-default permissions."""
    os.chmod(tmp, (0o777 if tmp.is_dir() else 0o666) & ~_umask())
    os.replace(tmp, final)


def temporary_path(final: Path) -> Path:
    """A new empty temporary file next to `final`, for writers that need a path (torch.save)."""
    fd, tmp = tempfile.mkstemp(dir=final.parent, prefix=f".{final.name}.")
    os.close(fd)
    return Path(tmp)


def temporary_dir(final: Path) -> Path:
    """A new empty temporary folder next to `final`."""
    return Path(tempfile.mkdtemp(dir=final.parent, prefix=f".{final.name}."))


@contextmanager
def open_atomic(final: Path, mode: str = "w") -> Iterator[IO]:
    """A file object whose content appears at `final` only when the block ends without error."""
    tmp = temporary_path(final)
    try:
        with open(tmp, mode) as f:
            yield f
        publish(tmp, final)
    finally:
        tmp.unlink(missing_ok=True)
