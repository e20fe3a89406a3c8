"""The house rules that a reader of the repository relies on: modules of one job (at most 400
lines), nothing that points outside the repository, the packages of the data flow."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MAX_LINES = 400
SKIP = {".git", ".venv", "out", "build", "dist", ".hypothesis", ".pytest_cache", "__pycache__"}
TEXT = {".py", ".md", ".toml", ".sh", ".txt", ".xml", ".cfg", ".ini", ".yml", ".yaml"}


def _files(suffixes):
    for p in ROOT.rglob("*"):
        if p.is_file() and p.suffix in suffixes and not (set(p.relative_to(ROOT).parts) & SKIP):
            yield p


def test_no_module_is_over_400_lines():
    long = {
        str(p.relative_to(ROOT)): n
        for p in (ROOT / "mavplan").rglob("*.py")
        if (n := len(p.read_text().splitlines())) > MAX_LINES
    }
    assert not long, f"modules over {MAX_LINES} lines: {long}"


def test_nothing_cites_a_file_outside_the_repository():
    outside = re.compile(r"CONVENTIONS\.md|\.\./shared|/work/|shared/sitl|shared/px4")
    found = [
        f"{p.relative_to(ROOT)}:{i}"
        for p in _files(TEXT)
        if p.name != Path(__file__).name
        for i, line in enumerate(p.read_text(errors="replace").splitlines(), 1)
        if outside.search(line)
    ]
    assert not found, found


def test_the_packages_follow_the_data_flow():
    packages = sorted(p.parent.name for p in (ROOT / "mavplan").glob("*/__init__.py"))
    assert packages == ["batch", "cli", "mavlink", "mission", "missionfiles", "planning", "replan", "sim", "threats"]
    top = sorted(p.name for p in (ROOT / "mavplan").glob("*.py"))
    assert top == ["__init__.py", "__main__.py", "atomic.py", "enums.py", "errors.py", "geo.py", "plot.py"]
