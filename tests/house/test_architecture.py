"""The house's rule that import-linter cannot state: no package reaches into another's
private module.

``robethichor.<pkg>._<module>`` is private to ``<pkg>``: other packages import the names
``<pkg>/__init__.py`` exports. The root's own ``_errors``, ``_model`` and ``_resources``
are the shared foundation of every package and are allowed everywhere. The layer
arrows themselves are checked by import-linter (``lint-imports`` in ``.ci/run``, the
contracts in ``pyproject.toml``).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[2] / "robethichor"


def _imports(source: str) -> list[tuple[int, str]]:
    tree = ast.parse(source)
    found: list[tuple[int, str]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.append((node.lineno, node.module))
            found.extend((node.lineno, f"{node.module}.{alias.name}") for alias in node.names)
        elif isinstance(node, ast.Import):
            found.extend((node.lineno, alias.name) for alias in node.names)
    return found


def _violations(source: str, own: str) -> list[str]:
    """Private modules of packages other than ``own`` that ``source`` imports."""
    bad = []
    for line, name in _imports(source):
        parts = name.split(".")
        if parts[0] != "robethichor" or len(parts) < 3:
            continue
        package, module = parts[1], parts[2]
        if package.startswith("_") or package == own:
            continue
        if module.startswith("_"):
            bad.append(f"line {line} imports {name}")
    return bad


def test_the_rule_catches_a_private_import_and_allows_public_ones() -> None:
    source = (
        "from robethichor.ontology._loading import load_profile\n"
        "from robethichor.ontology import load_status\n"
        "from robethichor._errors import InputError\n"
        "from robethichor.cli._helpers import x\n"
    )
    assert _violations(source, own="cli") == [
        "line 1 imports robethichor.ontology._loading",
        "line 1 imports robethichor.ontology._loading.load_profile",
    ]


@pytest.mark.parametrize(
    "path", sorted(PACKAGE.rglob("*.py")), ids=lambda p: str(p.relative_to(PACKAGE))
)
def test_no_package_imports_another_packages_private_module(path: Path) -> None:
    relative = path.relative_to(PACKAGE)
    own = relative.parts[0] if len(relative.parts) > 1 else ""
    assert _violations(path.read_text(encoding="utf-8"), own) == []
