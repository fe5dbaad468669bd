"""The README's examples run as written: every code block right after a `<!-- runnable -->` line."""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")
RUNNABLE = re.compile(r"^<!-- runnable -->\n```(\w+)\n(.*?)\n```", re.MULTILINE | re.DOTALL)


def blocks(language: str) -> list[str]:
    return [code for lang, code in RUNNABLE.findall(README) if lang == language]


def test_readme_opens_with_the_two_commands_unmarked():
    first = re.search(r"```(\w+)\n(.*?)\n```", README, re.DOTALL)
    assert [line.split("#")[0].strip() for line in first.group(2).splitlines()] == ["make run", "make test"]
    assert "<!-- runnable -->" not in README[:first.start()]
    assert len(blocks("python")) >= 2 and blocks("bash")


def test_python_blocks_run_in_order_after_make_run(tiny_pipeline, tmp_path):
    """The blocks as one script, in a folder laid out as `make run` leaves the repository (the
    smoke config, a registry with `gnp-boxes-gnp@champion`); the registry is the tiny pipeline's
    store, named by MLFLOW_TRACKING_URI."""
    (tmp_path / "configs").mkdir()
    shutil.copy(ROOT / "configs" / "smoke.yaml", tmp_path / "configs")
    script = "\n\n".join(blocks("python"))
    env = os.environ | {"MLFLOW_TRACKING_URI": tiny_pipeline.tracking_uri}
    done = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, capture_output=True, text=True,
                          timeout=300, check=False, env=env)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "most feasible grasp under 10 N" in done.stdout


@pytest.mark.skipif(not (ROOT / ".venv" / "bin" / "gnp").exists(), reason="needs the .venv of `make`")
@pytest.mark.parametrize("line", [line for block in blocks("bash") for line in block.splitlines()
                                  if line.strip() and not line.startswith("#")])
def test_shell_lines_run_in_the_repository(line):
    done = subprocess.run(shlex.split(line, comments=True), cwd=ROOT, capture_output=True, text=True,
                          timeout=120, check=False)
    assert done.returncode == 0, done.stderr[-3000:]
