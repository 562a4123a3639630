"""No ``Any`` at a package's border without its reason; no ``# type: ignore`` without its.

Issue 19: "No ``Any`` in a public signature or at a package border; each one
that remains says why on its line. ``# type: ignore`` only with an error code
and a reason." mypy --strict cannot say this (it accepts an explicit ``Any``
anywhere), so this file reads the library with ``ast``.

The border, found from the source rather than listed by hand:

* each package's public API: the names in ``__all__`` of ``robethichor/__init__.py``
  and of every ``robethichor/<package>/__init__.py``, followed through the
  re-exports to where they are defined;
* every name one package imports from another (``from robethichor.<other>...``
  anywhere in a module, also inside functions and ``if TYPE_CHECKING:``; the
  root's ``_errors``, ``_model``, ... count as a package of their own).

For each such name the checker reads: a function's parameters and return; a
class's bases, public fields (class-level annotations, ``self.<name>: T`` in
``__init__``), public methods and dunders, public nested classes, and the same
of each base class the library defines; a module-level alias or constant (its
annotation and value). A name inside one of those annotations that is a
module-level alias is read too, so ``JSON = dict[str, Any]`` is caught where
``def f() -> JSON`` is exported.

The reason form: an ``Any`` that stays carries ``# Any: <why>`` on the line the
``Any`` is on (``def f(x: Any) -> None:  # Any: <why>``). A ``# type: ignore``
in the library reads ``# type: ignore[<code>]  # <why>`` (one or more codes,
then a second comment with the reason).
"""

from __future__ import annotations

import ast
import io
import re
import tokenize
from collections.abc import Iterator
from dataclasses import dataclass, field
from functools import cache, cached_property
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
LIBRARY = ROOT / "robethichor"

ANY_REASON = re.compile(r"#\s*Any:\s*\S")
TYPE_IGNORE = re.compile(r"type:\s*ignore")
TYPE_IGNORE_WELL_FORMED = re.compile(
    r"#\s*type:\s*ignore\[[a-z0-9-]+(?:,\s*[a-z0-9-]+)*\]\s*#\s*\S")


@dataclass(frozen=True)
class Module:
    name: str
    path: Path
    source: str
    tree: ast.Module
    is_package: bool
    #: Every ``from ... import`` anywhere in the module, and each ``<name>.<attr>`` it
    #: reads, by ``name``: one walk over the tree at load instead of one per import.
    imports: list[ast.ImportFrom] = field(default_factory=list)
    attributes: dict[str, list[str]] = field(default_factory=dict)

    @cached_property
    def comments(self) -> dict[int, list[str]]:
        """Tokenized only when asked (a file with an ``Any`` found): tokenize is slow."""
        return _comments(self.source)

    @property
    def package(self) -> str:
        """The top package: ``robethichor.ontology._x`` -> ``ontology``; root modules -> ``""``."""
        parts = self.name.split(".")
        if len(parts) == 1:
            return ""
        if len(parts) == 2 and not self.is_package:
            return ""
        return parts[1]


@dataclass(frozen=True)
class Finding:
    path: Path
    line: int
    where: str

    def __str__(self) -> str:
        return f"{self.path}:{self.line}: {self.where}"


def _comments(source: str) -> dict[int, list[str]]:
    found: dict[int, list[str]] = {}
    for token in tokenize.generate_tokens(io.StringIO(source).readline):
        if token.type == tokenize.COMMENT:
            found.setdefault(token.start[0], []).append(token.string)
    return found


def load_modules(library: Path) -> dict[str, Module]:
    """Every module under ``library`` (a package folder), keyed by dotted name."""
    modules: dict[str, Module] = {}
    for path in sorted(library.rglob("*.py")):
        parts = list(path.relative_to(library.parent).with_suffix("").parts)
        is_package = parts[-1] == "__init__"
        if is_package:
            parts.pop()
        source = path.read_text(encoding="utf-8")
        module = Module(".".join(parts), path, source, ast.parse(source), is_package)
        for node in ast.walk(module.tree):
            if isinstance(node, ast.ImportFrom):
                module.imports.append(node)
            elif isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name):
                module.attributes.setdefault(node.value.id, []).append(node.attr)
        modules[module.name] = module
    return modules


@cache
def the_library() -> dict[str, Module]:
    """``robethichor/`` loaded once for the three tests that read it."""
    return load_modules(LIBRARY)


def _absolute(module: Module, node: ast.ImportFrom) -> str:
    if node.level == 0:
        return node.module or ""
    base = module.name.split(".") if module.is_package else module.name.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _top_statements(body: list[ast.stmt]) -> Iterator[ast.stmt]:
    """A module's own statements, also those under ``if``/``try`` (``TYPE_CHECKING``, fallbacks)."""
    for node in body:
        yield node
        if isinstance(node, ast.If):
            yield from _top_statements(node.body)
            yield from _top_statements(node.orelse)
        elif isinstance(node, ast.Try):
            for block in (node.body, node.orelse, node.finalbody):
                yield from _top_statements(block)
            for handler in node.handlers:
                yield from _top_statements(handler.body)


def _assigned_names(node: ast.stmt) -> list[str]:
    if isinstance(node, ast.Assign):
        return [t.id for t in node.targets if isinstance(t, ast.Name)]
    if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
        return [node.target.id]
    return []


Definition = tuple[Module, ast.stmt]


class Reader:
    """Resolves names to their definitions and collects the ``Any``s the border shows."""

    def __init__(self, modules: dict[str, Module]) -> None:
        self.modules = modules
        self.findings: dict[tuple[Path, int], Finding] = {}
        self._done: set[tuple[str, int]] = set()

    # -- resolving -------------------------------------------------------------------
    def resolve(self, module: Module, name: str, seen: frozenset[str] = frozenset()
                ) -> Definition | Module | None:
        """Where ``name`` as bound in ``module`` is defined: a statement, or a module."""
        key = f"{module.name}:{name}"
        if key in seen:
            return None
        seen = seen | {key}
        for node in _top_statements(module.tree.body):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
                if node.name == name:
                    return module, node
            elif name in _assigned_names(node):
                return module, node
            elif isinstance(node, ast.ImportFrom):
                for alias in node.names:
                    if (alias.asname or alias.name) == name:
                        return self._resolve_import(_absolute(module, node), alias.name, seen)
        if module.is_package and f"{module.name}.{name}" in self.modules:
            return self.modules[f"{module.name}.{name}"]
        return None

    def _resolve_import(self, target: str, name: str, seen: frozenset[str]
                        ) -> Definition | Module | None:
        if f"{target}.{name}" in self.modules:
            return self.modules[f"{target}.{name}"]
        if target in self.modules:
            return self.resolve(self.modules[target], name, seen)
        return None

    # -- reading ---------------------------------------------------------------------
    def read(self, found: Definition | Module | None, where: str) -> None:
        if found is None or isinstance(found, Module):
            return
        module, node = found
        if (module.name, node.lineno) in self._done:
            return
        self._done.add((module.name, node.lineno))
        label = f"{module.name}.{where}"
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            self._function(module, node, label)
        elif isinstance(node, ast.ClassDef):
            self._class(module, node, label)
        elif isinstance(node, ast.Assign | ast.AnnAssign):
            if isinstance(node, ast.AnnAssign):
                self._annotation(module, node.annotation, label)
            if node.value is not None:
                self._annotation(module, node.value, label)

    def _function(self, module: Module, node: ast.FunctionDef | ast.AsyncFunctionDef,
                  label: str) -> None:
        arguments = node.args
        every = [*arguments.posonlyargs, *arguments.args, *arguments.kwonlyargs]
        every += [a for a in (arguments.vararg, arguments.kwarg) if a is not None]
        for argument in every:
            if argument.annotation is not None:
                self._annotation(module, argument.annotation, f"{label}({argument.arg})")
        if node.returns is not None:
            self._annotation(module, node.returns, f"{label} -> return")

    def _class(self, module: Module, node: ast.ClassDef, label: str) -> None:
        for base in [*node.bases, *(k.value for k in node.keywords)]:
            self._annotation(module, base, f"{label} (base)")
            if isinstance(base, ast.Name):
                self.read(self.resolve(module, base.id), base.id)
        for item in node.body:
            if isinstance(item, ast.AnnAssign) and isinstance(item.target, ast.Name):
                if _public(item.target.id):
                    self._annotation(module, item.annotation, f"{label}.{item.target.id}")
            elif isinstance(item, ast.FunctionDef | ast.AsyncFunctionDef) and _public(item.name):
                self._function(module, item, f"{label}.{item.name}")
                if item.name == "__init__":
                    self._instance_fields(module, item, label)
            elif isinstance(item, ast.ClassDef) and _public(item.name):
                self._class(module, item, f"{label}.{item.name}")

    def _instance_fields(self, module: Module, init: ast.FunctionDef | ast.AsyncFunctionDef,
                         label: str) -> None:
        for item in ast.walk(init):
            if (isinstance(item, ast.AnnAssign) and isinstance(item.target, ast.Attribute)
                    and isinstance(item.target.value, ast.Name) and item.target.value.id == "self"
                    and _public(item.target.attr)):
                self._annotation(module, item.annotation, f"{label}.{item.target.attr}")

    def _annotation(self, module: Module, expression: ast.expr, where: str,
                    line_offset: int = 0) -> None:
        for item in ast.walk(expression):
            if isinstance(item, ast.Constant) and isinstance(item.value, str):
                try:
                    inner = ast.parse(item.value, mode="eval").body
                except SyntaxError:
                    continue
                self._annotation(module, inner, where, line_offset + item.lineno - 1)
            elif (isinstance(item, ast.Name) and item.id == "Any") or (
                    isinstance(item, ast.Attribute) and item.attr == "Any"):
                line = line_offset + item.lineno
                self.findings.setdefault((module.path, line), Finding(module.path, line, where))
            elif isinstance(item, ast.Name):
                found = self.resolve(module, item.id)
                if found is not None and not isinstance(found, Module) and isinstance(
                        found[1], ast.Assign | ast.AnnAssign):
                    self.read(found, item.id)


def _public(name: str) -> bool:
    return not name.startswith("_") or (name.startswith("__") and name.endswith("__"))


def _all_names(module: Module) -> list[str]:
    for node in module.tree.body:
        if "__all__" in _assigned_names(node):
            value = node.value if isinstance(node, ast.Assign | ast.AnnAssign) else None
            if isinstance(value, ast.List | ast.Tuple):
                return [e.value for e in value.elts
                        if isinstance(e, ast.Constant) and isinstance(e.value, str)]
    return []


def _border_imports(module: Module, modules: dict[str, Module]
                    ) -> Iterator[tuple[Module, str]]:
    """(the module a name is imported from, the name) for each import from another package."""
    for node in module.imports:
        target = _absolute(module, node)
        source = modules.get(target)
        if source is None or source.package == module.package:
            continue
        for alias in node.names:
            if f"{target}.{alias.name}" in modules:
                sub = modules[f"{target}.{alias.name}"]
                yield from _attribute_uses(module, alias.asname or alias.name, sub)
            else:
                yield source, alias.name


def _attribute_uses(module: Module, bound: str, target: Module) -> Iterator[tuple[Module, str]]:
    """``bound.<name>`` in ``module``, where ``bound`` is the module ``target`` imported whole."""
    if target.package == module.package:
        return
    for attr in module.attributes.get(bound, []):
        yield target, attr


def unexplained_any(modules: dict[str, Module]) -> list[Finding]:
    """Each ``Any`` at the border of library ``modules`` without ``# Any: <why>`` on its line."""
    reader = Reader(modules)
    for module in modules.values():
        if module.is_package:
            for name in _all_names(module):
                reader.read(reader.resolve(module, name), name)
        for source, name in _border_imports(module, modules):
            reader.read(reader.resolve(source, name), name)
    by_path = {m.path: m for m in modules.values()}  # comments: only files with a finding
    return sorted((f for f in reader.findings.values() if not any(
                       ANY_REASON.search(c) for c in by_path[f.path].comments.get(f.line, []))),
                  key=lambda f: (str(f.path), f.line))


def bad_type_ignores(modules: dict[str, Module]) -> list[str]:
    """Each ``# type: ignore`` in ``modules`` without ``[code]`` and a ``# reason`` after it.

    A module whose text never matches ``type: ignore`` has no such comment, so only
    the others are tokenized.
    """
    bad = []
    for module in sorted(modules.values(), key=lambda m: m.path):
        if not TYPE_IGNORE.search(module.source):
            continue
        for line, found in module.comments.items():
            for comment in found:
                if TYPE_IGNORE.search(comment) and not TYPE_IGNORE_WELL_FORMED.search(comment):
                    bad.append(f"{module.path}:{line}: {comment}")
    return bad


# -- the library -------------------------------------------------------------------------

def test_every_any_at_a_package_border_says_why() -> None:
    found = [str(f).replace(str(ROOT) + "/", "") for f in unexplained_any(the_library())]
    assert found == [], f"{len(found)} Any at the border without '# Any: <why>':\n" + "\n".join(
        found)


def test_the_checker_finds_every_exported_name() -> None:
    """A re-export form the resolver did not follow would hide its ``Any`` from the check."""
    modules = the_library()
    reader = Reader(modules)
    lost = [f"{m.name}.{name}" for m in modules.values() if m.is_package
            for name in _all_names(m) if reader.resolve(m, name) is None]
    assert lost == []
    assert sum(len(_all_names(m)) for m in modules.values() if m.is_package) > 200


def test_every_type_ignore_has_a_code_and_a_reason() -> None:
    found = [b.replace(str(ROOT) + "/", "") for b in bad_type_ignores(the_library())]
    assert found == [], "\n".join(found)


# -- the checkers can fail: small synthetic libraries ----------------------------------------

def _library(tmp_path: Path, files: dict[str, str]) -> dict[str, Module]:
    for name, text in files.items():
        path = tmp_path / "lib" / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
    return load_modules(tmp_path / "lib")


SYNTHETIC = {
    "__init__.py": "",
    "low/__init__.py": ("from ._impl import Box, JSON, load, loose\n"
                        "__all__ = ['Box', 'load', 'JSON']\n"),
    "low/_impl.py": (
        "from typing import Any\n"
        "JSON = dict[str, Any]\n"  # line 2: an exported alias
        "def load(path: str) -> 'JSON': ...\n"
        "def loose(x: Any) -> None: ...\n"  # line 4: imported by high, not exported
        "def hidden(x: Any) -> None: ...\n"  # line 5: neither: not the border
        "class _Base:\n"
        "    def shared(self) -> Any: ...\n"  # line 7: a public method of an exported class's base
        "class Box(_Base):\n"
        "    size: Any\n"  # line 9: a public field
        "    _secret: Any\n"  # line 10: private
        "    def __init__(self, v: Any) -> None:\n"  # line 11
        "        self.v: Any = v\n"  # line 12: a public instance field
        "    def _inner(self, x: Any) -> None: ...\n"  # line 13: private method
        "    def kept(self, x: Any) -> None: ...  # Any: a reason\n"  # line 14: explained
    ),
    "high/__init__.py": "",
    "high/_use.py": "from ..low import loose\nfrom ..low import _impl\n_impl.hidden\n",
}


def test_the_any_checker_catches_a_bare_any_at_the_border(tmp_path: Path) -> None:
    library = _library(tmp_path, SYNTHETIC)
    lines = [f.line for f in unexplained_any(library) if f.path.name == "_impl.py"]
    # 5 is caught too: high reaches it as _impl.hidden (a module imported whole).
    assert lines == [2, 4, 5, 7, 9, 11, 12]


def test_the_any_checker_leaves_private_code_alone(tmp_path: Path) -> None:
    files = dict(SYNTHETIC, **{"high/_use.py": "from ..low import load\n"})
    library = _library(tmp_path, files)
    lines = [f.line for f in unexplained_any(library)]
    assert 5 not in lines and 10 not in lines and 13 not in lines and 14 not in lines
    assert 4 not in lines  # loose is neither exported nor imported by another package


def test_the_any_checker_reads_a_reason_only_on_the_any_line(tmp_path: Path) -> None:
    files = {
        "__init__.py": "",
        "low/__init__.py": "from ._impl import f\n__all__ = ['f']\n",
        "low/_impl.py": ("from typing import Any\n"
                         "def f(  # Any: on the wrong line\n"
                         "    x: Any,\n"
                         ") -> None: ...\n"),
    }
    assert [f.line for f in unexplained_any(_library(tmp_path, files))] == [3]


def test_the_type_ignore_checker_wants_a_code_and_a_reason(tmp_path: Path) -> None:
    library = _library(tmp_path, {"m.py": (
        "a = 1  # type: ignore\n"
        "b = 2  # type: ignore[assignment]\n"
        "c = 3  # type: ignore  # a reason but no code\n"
        "d = 4  # type: ignore[assignment]  # the reason\n"
        "e = 5  # type: ignore[arg-type, union-attr]  # two codes, one reason\n"
    )})
    assert [int(b.split(":")[1]) for b in bad_type_ignores(library)] == [1, 2, 3]
