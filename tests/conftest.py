"""Suite-wide test settings.

Hypothesis' "too slow" health check measures data generation against wall
time; on a loaded 2-core CI machine it can fail a correct property test, so it
is suppressed. Each property test sets its own example count and has no
per-example deadline.

The suite runs on two pytest-xdist workers, one test file per worker at a time
(``--dist loadfile`` in pyproject; docs/testing.md, "Time", says why two). Files
with ``slow`` tests are handed out first, so the long ones (the 10,000-run fault
tests, the published grid, the browser story) run side by side at the start
rather than one alone at the end.
Only the order of whole files changes: a file's own tests keep theirs.

Waiting for a started process (an agent, a router, a fleet, a server thread) has
one bound, ``agent_support.READY_S`` (120 s, ``ROBETHICHOR_TEST_READY_S``
overrides it), so a busy machine slows the suite down but never fails it.

``validate`` and ``explain`` keep validation reports in the user's cache folder
(robethichor/ontology/_kept_reports.py). The suite must not write into a home
folder nor read reports a previous run left there, so each worker points
``ROBETHICHOR_CACHE_DIR`` (inherited by every command the tests start) at a
folder of its own, removed at the end; tests of the cache set their own.

The fast part (``-m "not slow"``) does not import a test file whose module-level
``pytestmark`` carries ``slow``: every test in it would be deselected anyway, and
each worker would still pay its assertion rewriting and its imports (agent
processes' helpers, playwright, Zenoh; about a quarter of what collection costs).
Only that exact expression is handled; any other ``-m`` collects every file.
"""

from __future__ import annotations

import ast
import gc
import io
import os
import re
import shutil
import tempfile
import tokenize
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

settings.register_profile("robethichor", suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("robethichor")

_CACHE_DIR = "ROBETHICHOR_CACHE_DIR"
_cache_key = pytest.StashKey[tuple[str, str | None]]()


def pytest_configure(config: pytest.Config) -> None:
    folder = tempfile.mkdtemp(prefix="robethichor-test-cache-")
    config.stash[_cache_key] = (folder, os.environ.get(_CACHE_DIR))
    os.environ[_CACHE_DIR] = folder


def pytest_unconfigure(config: pytest.Config) -> None:
    folder, before = config.stash.get(_cache_key, (None, None))
    if folder is None:
        return
    if before is None:
        os.environ.pop(_CACHE_DIR, None)
    else:
        os.environ[_CACHE_DIR] = before
    shutil.rmtree(folder, ignore_errors=True)


_FAST_PART = "not slow"
_PYTESTMARK = re.compile(r"^pytestmark\s*=", re.MULTILINE)


def _module_is_slow(path: Path) -> bool:
    """Whether the module-level ``pytestmark`` of ``path`` names ``pytest.mark.slow``.

    Reads only that one statement (tokenize finds where it ends), not the whole
    module: parsing every test file would cost a good part of what skipping saves.
    """
    text = path.read_text(encoding="utf-8")
    found = _PYTESTMARK.search(text)
    if found is None:
        return False
    rest = text[found.start():]
    tokens = tokenize.generate_tokens(io.StringIO(rest).readline)
    try:
        end = next(t.end for t in tokens if t.type in (tokenize.NEWLINE, tokenize.ENDMARKER))
        statement = ast.parse("".join(rest.splitlines(keepends=True)[:end[0]]))
    except (SyntaxError, tokenize.TokenError, StopIteration):
        return False  # collected as usual, so pytest reports what is wrong
    return any(isinstance(node, ast.Attribute) and node.attr == "slow"
               and isinstance(node.value, ast.Attribute) and node.value.attr == "mark"
               and isinstance(node.value.value, ast.Name) and node.value.value.id == "pytest"
               for node in ast.walk(statement))


def pytest_ignore_collect(collection_path: Path, config: pytest.Config) -> bool | None:
    if (" ".join(config.option.markexpr.split()) != _FAST_PART or collection_path.suffix != ".py"
            or not collection_path.name.startswith("test_")):
        return None
    return True if _module_is_slow(collection_path) else None


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    slow_files = {item.path for item in items if item.get_closest_marker("slow")}
    items.sort(key=lambda item: item.path not in slow_files)  # stable: order within a file kept


def pytest_collection_finish(session: pytest.Session) -> None:
    """Leave what collection built (modules, parametrize lists, fixtures' code) out of the GC.

    Each full collection of the cyclic garbage collector walks every tracked
    object; after collection a worker holds the library, rdflib, pyshacl, FastAPI
    and hypothesis, so each walk re-reads them while tests create and drop their
    own objects. ``gc.freeze()`` moves them to the permanent generation: only the
    tests' objects are walked (measured 3 to 8 % less CPU, tests/negotiation,
    tests/cli, tests/ontology). What a test allocates is collected as before.
    """
    gc.freeze()
