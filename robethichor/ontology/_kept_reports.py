"""Validation reports kept on disk between commands, keyed by content (issue 20).

``robethichor validate`` and ``explain`` validate the same bytes run after run (the
bundled examples, the README's persona), and starting pyshacl (importing it builds
rdflib's SPARQL grammar with pyparsing, some 0.15 s) plus its runs were a good part of
such a command's time. A report is pyshacl's verdict on exact content, so it is kept
under a key naming all of that content:

* the caller's key: the documents' bytes (with kind, format, base and name), the
  domain files' bytes and the shapes files' bytes, as content digests;
* the code that gave the verdict: this package's ontology modules and the installed
  pyshacl, rdflib and pyoxigraph, by path, size and modification time (an upgrade or
  an edit is a new key, never a stale verdict).

The same key gives the kept report without a run; anything changed is a new key and a
real pyshacl run. Only a process that asks for it keeps reports
(``keep_reports_on_disk``, or within ``reports_kept_on_disk``): the ``validate`` and
``explain`` commands do while they validate, an agent does for its domain's check at
start (the operator's files); what peers and users upload to a running agent, and
the library by default, are not kept. The folder is ``$ROBETHICHOR_CACHE_DIR``, else
``$XDG_CACHE_HOME/robethichor`` (``~/.cache/robethichor``); ``ROBETHICHOR_NO_CACHE=1``
turns it off. Its files are as trusted as the user's own installation (whoever may
write them may write site-packages too). A file that cannot be read or does not parse
is a miss, and a folder that cannot be written is simply not used.
"""

from __future__ import annotations

import contextlib
import contextvars
import hashlib
import importlib.util
import json
import os
import random
import tempfile
from collections.abc import Iterator, Sequence
from dataclasses import asdict
from functools import lru_cache
from pathlib import Path

from ._report import ValidationReport, Violation

__all__ = ["keep_report", "keep_reports_on_disk", "kept_report", "reports_folder",
           "reports_kept_on_disk"]

#: The format of a kept file; a change of it is a change of every key.
_FORMAT = "robethichor-report-1"
#: Files kept at most; beyond, the least recently written go (checked now and then).
_MOST = 4096

#: Where this context keeps reports (None: not on disk). A context variable, not a module
#: global: a command's choice stays within its own thread or task and ends with its block.
_folder: contextvars.ContextVar[Path | None] = contextvars.ContextVar(
    "robethichor_reports_folder", default=None)


def reports_folder() -> Path | None:
    """Where reports are kept in this process (None: not kept on disk)."""
    return _folder.get()


def keep_reports_on_disk(folder: Path | None = None, *, enabled: bool = True) -> Path | None:
    """Keep validation reports in ``folder`` (default: the user's cache folder, see above).

    ``enabled=False`` stops keeping them. ``ROBETHICHOR_NO_CACHE`` set to anything but
    ``""`` or ``0`` wins over both. Returns the folder in use, or None.
    """
    if not enabled or os.environ.get("ROBETHICHOR_NO_CACHE", "") not in ("", "0"):
        _folder.set(None)
        return None
    if folder is None:
        named = os.environ.get("ROBETHICHOR_CACHE_DIR")
        if named:
            folder = Path(named)
        else:
            base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
            folder = Path(base) / "robethichor"
    kept = folder / "reports"
    _folder.set(kept)
    return kept


@contextlib.contextmanager
def reports_kept_on_disk(folder: Path | None = None) -> Iterator[Path | None]:
    """Keep reports on disk (``keep_reports_on_disk``) within the block, as before after it.

    A command keeps them while it validates; whatever runs after it in the same
    process (a test, an embedding program) is as it was.
    """
    before = _folder.set(_folder.get())
    try:
        yield keep_reports_on_disk(folder)
    finally:
        _folder.reset(before)


def _stat_line(path: str) -> str:
    try:
        info = os.stat(path)
    except OSError:
        return f"{path} missing"
    return f"{path} {info.st_size} {info.st_mtime_ns}"


@lru_cache(maxsize=1)
def _code_stamp() -> str:
    """The code a verdict depends on: our ontology modules, pyshacl, rdflib, pyoxigraph.

    By path, size and modification time of each of our modules and of each library's
    entry file (an installer rewrites it), found without importing the libraries.
    """
    lines = [_FORMAT]
    here = Path(__file__).resolve().parent
    lines.extend(_stat_line(str(p)) for p in sorted(here.glob("*.py")))
    for name in ("pyshacl", "rdflib", "pyoxigraph"):
        spec = importlib.util.find_spec(name)
        lines.append(_stat_line(spec.origin) if spec and spec.origin else f"{name} absent")
    return hashlib.sha256("\n".join(lines).encode()).hexdigest()


def _file(key: Sequence[str]) -> Path | None:
    folder = _folder.get()
    if folder is None:
        return None
    text = "\0".join((_code_stamp(), *key))
    return folder / (hashlib.sha256(text.encode()).hexdigest()[:40] + ".json")


def kept_report(key: Sequence[str]) -> ValidationReport | None:
    """The report kept under ``key``, or None (nothing kept, not readable, another key)."""
    path = _file(key)
    if path is None:
        return None
    try:
        data = json.loads(path.read_bytes())
        if data["stamp"] != _code_stamp() or data["key"] != list(key):
            return None
        return ValidationReport(conforms=bool(data["conforms"]), violations=tuple(
            Violation(**found) for found in data["violations"]))
    except (OSError, ValueError, KeyError, TypeError):
        return None


def keep_report(key: Sequence[str], report: ValidationReport) -> None:
    """Keep ``report`` under ``key`` (written whole, then renamed: readers never see half)."""
    path = _file(key)
    if path is None:
        return
    data = {"stamp": _code_stamp(), "key": list(key), "conforms": report.conforms,
            "violations": [asdict(v) for v in report.violations]}
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        handle, temporary = tempfile.mkstemp(dir=path.parent, suffix=".part")
        with os.fdopen(handle, "w", encoding="utf-8") as out:
            json.dump(data, out, ensure_ascii=False)
        os.replace(temporary, path)
    except OSError:
        return  # a folder that cannot be written is not used
    if random.random() < 1 / 64:  # noqa: S311 (when to tidy, not a secret)
        _tidy(path.parent)


def _tidy(folder: Path) -> None:
    """Remove the least recently written files beyond ``_MOST`` (and stray ``.part`` files)."""
    with contextlib.suppress(OSError):
        entries = sorted(os.scandir(folder), key=lambda e: e.stat().st_mtime_ns)
        for entry in entries[:max(0, len(entries) - _MOST)]:
            with contextlib.suppress(OSError):
                os.unlink(entry.path)
