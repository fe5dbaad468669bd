"""docs/design.md is the design the code points at: every `docs/design.md §N` reference in the
repository names one of its numbered headings, and no file points at the out-of-repository
document it replaced."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DESIGN = ROOT / "docs" / "design.md"
SOURCES = ("gnp", "flows", "tests", "configs", "notebooks", "docs")
TOP_LEVEL = ("README.md", "Makefile", "pyproject.toml")
TEXT_SUFFIXES = {".py", ".md", ".yaml", ".yml", ".ipynb", ".toml", ".txt", ".cfg", ".ini"}
HEADING = re.compile(r"^## (\d+)\. (.+)$", re.MULTILINE)
REFERENCE = re.compile(r"docs/design\.md §(\d+)(?:\s*[–-]\s*§(\d+))?")
OLD_NAME = "SP" + "EC"
"""The replaced document's name, spelt so that this file does not mention it either."""


def text_files() -> list[Path]:
    files = [ROOT / name for name in TOP_LEVEL if (ROOT / name).is_file()]
    for folder in SOURCES:
        files += [p for p in sorted((ROOT / folder).rglob("*")) if p.is_file()
                  and p.suffix in TEXT_SUFFIXES and not any(part.startswith(".") or part == "__pycache__"
                                                           for part in p.relative_to(ROOT).parts)]
    return files


def headings() -> dict[int, str]:
    found = HEADING.findall(DESIGN.read_text(encoding="utf-8"))
    numbers = [int(n) for n, _ in found]
    assert numbers == list(range(1, len(numbers) + 1)), f"sections numbered 1, 2, …: {numbers}"
    return {int(n): title for n, title in found}


def test_design_has_the_sections_the_code_relies_on():
    titles = headings()
    assert "Labelling protocol" in titles.values()
    assert any(t.startswith("Where gnp differs from the paper") for t in titles.values())
    assert OLD_NAME not in DESIGN.read_text(encoding="utf-8")


def test_every_design_reference_names_a_heading():
    titles = headings()
    references = 0
    for path in text_files():
        for line_no, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            for match in REFERENCE.finditer(line):
                for number in filter(None, match.groups()):
                    references += 1
                    assert int(number) in titles, (
                        f"{path.relative_to(ROOT)}:{line_no}: {match.group(0)} names no section "
                        f"of docs/design.md (it has §1–§{max(titles)})")
    assert references >= 30, "the code points at the design from its docstrings"
    internal = re.findall(r"§(\d+)", DESIGN.read_text(encoding="utf-8"))
    assert {int(n) for n in internal} <= set(titles), "design.md's own § references resolve"


def test_no_file_points_at_the_old_document():
    mentions = [f"{path.relative_to(ROOT)}:{line_no}"
                for path in text_files()
                for line_no, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1)
                if OLD_NAME in line]
    assert not mentions, f"{OLD_NAME} is not in the repository; point at docs/design.md: {mentions}"
