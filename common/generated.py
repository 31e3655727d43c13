"""Files generated from an airframe's data (a propulsion system written as JSBSim XML): written,
or checked against what would be written, by the generator's command line."""

from __future__ import annotations

from pathlib import Path


def write_or_check(path: Path, text: str, check: bool, how: str) -> int:
    """Write ``text`` to ``path``, or with ``check`` only say whether the file holds it: the
    exit code of a generator's command (1: out of date, ``how`` names the command that writes
    it)."""
    if check:
        current = path.read_text() if path.is_file() else ""
        if current != text:
            print(f"{path} is out of date: run {how}")
            return 1
        print(f"{path} is up to date")
        return 0
    path.write_text(text)
    print(f"wrote {path}")
    return 0
