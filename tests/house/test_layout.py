"""The tests' own layout: tests/<package>/test_*.py, support modules at tests/.

pytest imports each test file by its basename (prepend import mode, no
``__init__.py`` in tests/), so two files with one basename in two folders
would make the second fail to import; and a test file left at tests/ itself
would belong to no package's folder. The support modules the tests import
(``agent_support``, ``paper_personas``, ...) sit at tests/, which pyproject's
``pythonpath`` puts on sys.path.
"""

from __future__ import annotations

import tomllib
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
TESTS = ROOT / "tests"
PACKAGES = {p.name for p in (ROOT / "robethichor").iterdir()
            if p.is_dir() and (p / "__init__.py").exists()}
# Folders for tests that are not about one package: the docs' commands and the
# house rules over the whole tree.
OTHER_FOLDERS = {"docs", "house"}


def _test_files() -> list[Path]:
    return sorted(p for p in TESTS.rglob("test_*.py") if "data" not in p.relative_to(TESTS).parts)


def test_no_two_test_files_share_a_basename() -> None:
    counts = Counter(p.name for p in _test_files())
    assert [name for name, n in counts.items() if n > 1] == []


def test_every_test_file_sits_in_a_package_folder() -> None:
    misplaced = [str(p.relative_to(TESTS)) for p in _test_files()
                 if len(p.relative_to(TESTS).parts) != 2
                 or p.parent.name not in PACKAGES | OTHER_FOLDERS]
    assert misplaced == []


def test_the_support_modules_are_on_the_path_pyproject_names() -> None:
    config = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    assert config["tool"]["pytest"]["ini_options"]["pythonpath"] == ["tests"]
    support = sorted(p.stem for p in TESTS.glob("*.py") if not p.name.startswith("test_"))
    assert "agent_support" in support and "conftest" in support
    assert not list(TESTS.rglob("__init__.py")), "tests/ is not a package: files import by basename"


#: A test file longer than this holds several stories: split it by what it tests.
#: (.ci/house, which .ci/run runs, checks this limit too, with the library's: 550
#: lines a module and 80 a function.)
TEST_FILE_LINES = 800


def test_no_test_file_is_over_800_lines() -> None:
    long = {str(p.relative_to(TESTS)): n for p in _test_files()
            if (n := len(p.read_text(encoding="utf-8").splitlines())) > TEST_FILE_LINES}
    assert long == {}
