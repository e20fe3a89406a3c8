"""Write one benchmark's tables into its own marked section of a markdown file, leaving the rest
of the file as it is: the section is everything between ``<!-- begin NAME -->`` and
``<!-- end NAME -->`` (appended at the end when the file has none yet).

    from doc_section import replace_section
    replace_section(Path("docs/benchmarks.md"), "bench_range", text)
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


def replace_section(path: Path, name: str, text: str) -> None:
    """Put ``text`` in section ``name`` of ``path`` (written atomically)."""
    begin, end = f"<!-- begin {name} -->", f"<!-- end {name} -->"
    old = path.read_text() if path.exists() else ""
    block = f"{begin}\n{text.rstrip()}\n{end}"
    if begin in old and end in old:
        new = old[: old.index(begin)] + block + old[old.index(end) + len(end) :]
    else:
        new = old.rstrip() + ("\n\n" if old else "") + block + "\n"
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    with os.fdopen(fd, "w") as f:
        f.write(new)
    os.replace(tmp, path)
