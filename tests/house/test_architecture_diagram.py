"""docs/architecture.md's picture of the layers against pyproject's contracts and the code.

The page draws the package layers, tabulates who imports whom and lists the
module layers inside agent and ontology. Each is checked here against its
source of truth: the rows against import-linter's layers contract, the table
against the imports the code has (grimp, import-linter's own graph, so
``TYPE_CHECKING`` imports count as they do for ``lint-imports``) and against the
contracts (no arrow up a row, none into ontology from negotiation, transport or
audit), the module rows against the agent's and the ontology's contracts. A
change to the code or to a contract that leaves the page behind fails here,
naming the line to change.
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import grimp
import pytest

ROOT = Path(__file__).resolve().parents[2]
PAGE = ROOT / "docs" / "architecture.md"
CONTRACTS = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))[
    "tool"]["importlinter"]["contracts"]
PACKAGES = sorted(p.name for p in (ROOT / "robethichor").iterdir()
                  if p.is_dir() and (p / "__init__.py").exists())


def _blocks() -> list[str]:
    return re.findall(r"(?ms)^```\n(.*?)^```", PAGE.read_text(encoding="utf-8"))


def _contract(name_start: str) -> dict:
    found = [c for c in CONTRACTS if c["name"].startswith(name_start)]
    assert len(found) == 1, f"pyproject.toml has no single contract named {name_start!r}..."
    return found[0]


def _layers(contract: dict, prefix: str = "") -> list[frozenset[str]]:
    return [frozenset(part.strip().removeprefix(prefix) for part in layer.split("|"))
            for layer in contract["layers"]]


def _picture() -> tuple[list[frozenset[str]], str]:
    """The picture's rows of packages, top to bottom, and its ontology line."""
    block = next(b for b in _blocks() if b.lstrip().startswith("cli\n"))
    rows, beside = [], ""
    for line in block.splitlines():
        words = line.split()
        if not words or words == ["|"]:
            continue
        if words[0] == "ontology":
            beside = line
            continue
        rows.append(frozenset(w for w in words if w != "|"))
    return rows, beside


def _table() -> dict[str, set[str]]:
    text = PAGE.read_text(encoding="utf-8")
    found = re.findall(r"(?m)^\| (\w+) \| ([\w, -]+) \|$", text)
    table = {pkg: set() if imports.strip() == "-" else {i.strip() for i in imports.split(",")}
             for pkg, imports in found if pkg in PACKAGES}
    assert table, "docs/architecture.md has no '| package | imports |' table"
    return table


def _module_rows(package: str) -> list[frozenset[str]]:
    block = next((b for b in _blocks() if b.splitlines()[0] == package), None)
    assert block is not None, f"docs/architecture.md has no block of {package}'s module rows"
    rows = []
    for line in block.splitlines()[1:]:
        match = re.match(r"\s+(_\w+(?: \| _\w+)*)", line)
        assert match, f"not a row of modules: {line!r}"
        rows.append(frozenset(m.strip() for m in match.group(1).split("|")))
    return rows


def _code_imports() -> dict[str, set[str]]:
    graph = grimp.build_graph("robethichor", cache_dir=None)
    return {a: {b for b in PACKAGES if b != a and graph.direct_import_exists(
                importer=f"robethichor.{a}", imported=f"robethichor.{b}", as_packages=True)}
            for a in PACKAGES}


def test_the_pictures_rows_are_the_layers_contract() -> None:
    rows, _ = _picture()
    layers = _layers(_contract("Layers:"), "robethichor.")
    assert rows == layers, "docs/architecture.md's rows differ from pyproject's layers contract"


def test_the_picture_says_who_may_not_import_the_ontology() -> None:
    _, beside = _picture()
    forbidden = _contract("Negotiation, transport and audit never read the ontology")
    kept_out = {m.removeprefix("robethichor.") for m in forbidden["source_modules"]}
    named = set(re.findall(r"\w+", beside.split("never imported by", 1)[1].split(";")[0]))
    assert named - {"or"} == kept_out


def test_the_table_is_the_imports_the_code_has() -> None:
    table, code = _table(), _code_imports()
    assert set(table) == set(PACKAGES), "one row per package"
    differences = {pkg: {"page only": sorted(table[pkg] - code[pkg]),
                         "code only": sorted(code[pkg] - table[pkg])}
                   for pkg in PACKAGES if table[pkg] != code[pkg]}
    assert differences == {}, "change docs/architecture.md's table with the imports"


def test_every_arrow_of_the_table_keeps_to_the_contracts() -> None:
    layers = _layers(_contract("Layers:"), "robethichor.")
    row = {pkg: i for i, layer in enumerate(layers) for pkg in layer}
    forbidden = [(m.removeprefix("robethichor."), f.removeprefix("robethichor."))
                 for c in CONTRACTS if c["type"] == "forbidden"
                 for m in c["source_modules"] for f in c["forbidden_modules"]]
    wrong = [(a, b) for a, imports in _table().items() for b in imports
             if (a, b) in forbidden or (a in row and b in row and row[a] >= row[b])]
    assert wrong == []


@pytest.mark.parametrize(("package", "contract"), [("agent", "Agent:"), ("ontology", "Ontology:")])
def test_the_module_rows_are_the_packages_contract(package: str, contract: str) -> None:
    assert _module_rows(package) == _layers(_contract(contract)), (
        f"docs/architecture.md's block of {package}'s module rows differs from pyproject's "
        f"{contract!r} contract: change the page with the contract")
