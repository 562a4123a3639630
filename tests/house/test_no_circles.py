"""No import circle anywhere in the library, inside a package included (issue 19).

import-linter's layers hold the packages and the agent's and ontology's modules
in order; the other packages' modules have no contract, so a circle between two
of their modules (even through ``TYPE_CHECKING`` imports, which grimp counts as
import-linter does) would pass ``lint-imports``. This reads grimp's graph of
every module and fails on any strongly connected group of two or more modules.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

import grimp


def circles(imports: Mapping[str, Iterable[str]]) -> list[list[str]]:
    """The groups of two or more modules that import each other, each sorted (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for other in imports.get(node, ()):
            if other not in index:
                visit(other)
                low[node] = min(low[node], low[other])
            elif other in on_stack:
                low[node] = min(low[node], index[other])
        if low[node] == index[node]:
            group = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                group.append(member)
                if member == node:
                    break
            if len(group) > 1:
                found.append(sorted(group))

    for node in sorted(imports):
        if node not in index:
            visit(node)
    return sorted(found)


def test_the_check_finds_a_circle_through_three_modules() -> None:
    imports = {"p.a": ["p.b"], "p.b": ["p.c"], "p.c": ["p.a"], "p.d": ["p.a"]}
    assert circles(imports) == [["p.a", "p.b", "p.c"]]
    assert circles({"p.a": ["p.b"], "p.b": []}) == []


def test_no_module_of_the_library_is_in_an_import_circle() -> None:
    graph = grimp.build_graph("robethichor", cache_dir=None)
    imports = {m: sorted(i for i in graph.find_modules_directly_imported_by(m)
                         if i.startswith("robethichor"))
               for m in graph.modules if m.startswith("robethichor")}
    # A package's __init__ re-exports its modules, which import siblings by their
    # own names, not through the package: only module-to-module edges are circles.
    packages = {m for m in imports if any(o.startswith(m + ".") for o in imports)}
    edges = {m: [i for i in targets if i not in packages] for m, targets in imports.items()
             if m not in packages}
    assert circles(edges) == []
