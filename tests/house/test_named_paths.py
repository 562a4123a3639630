"""Every test file the library, the docs or the benchmarks name exists.

Docstrings and pages point readers at the test that shows a behaviour
("tests/app/test_app_units.py checks that no entry misses one"); when tests
move (they were regrouped into tests/<package>/), such a pointer silently goes
stale. This reads every ``tests/....py`` path written in the package, docs/,
benchmarks/, examples/, .ci/ and the README and fails on one that is missing.
"""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
NAMED = re.compile(r"\btests/[A-Za-z0-9_/]+\.py\b")
WHERE = ("robethichor", "docs", "benchmarks", "examples", ".ci")


def _texts() -> list[Path]:
    files = [ROOT / "README.md"]
    for folder in WHERE:
        files += [p for p in (ROOT / folder).rglob("*")
                  if p.is_file() and p.suffix in {".py", ".md", ".rq", ".ttl", ""}]
    return files


def missing_paths(text: str, root: Path) -> list[str]:
    """The ``tests/…py`` paths named in ``text`` that do not exist under ``root``."""
    return sorted({m for m in NAMED.findall(text) if not (root / m).exists()})


def test_the_checker_finds_a_stale_pointer(tmp_path: Path) -> None:
    (tmp_path / "tests" / "app").mkdir(parents=True)
    (tmp_path / "tests" / "app" / "test_here.py").write_text("")
    text = "see tests/app/test_here.py and tests/test_gone.py"
    assert missing_paths(text, tmp_path) == ["tests/test_gone.py"]


def test_every_named_test_file_exists() -> None:
    stale = {str(p.relative_to(ROOT)): found for p in _texts()
             if (found := missing_paths(p.read_text(encoding="utf-8", errors="replace"), ROOT))}
    assert stale == {}
