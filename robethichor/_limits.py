"""How much one input may hold: the caps on its terms, and regular files only.

Reading is bounded in bytes (``ontology._parse``); what an input *costs* is
bounded by these caps, in the terms that drive SHACL validation and
reasoning, so that no single upload (a REST body, an app import, a ROS
message, a file on the command line) costs more than about a second of CPU:

==============  =======  ==================================================
cap             default  counts
==============  =======  ==================================================
``grades``      500      grades of a profile (``re:hasGrade``), all contexts
``conditions``  500      condition assertions of a status (``re:hasAssertion``)
``attributes``  500      values of a context or of observations (literals)
``triples``     5000     triples of any one document, counted while parsing
==============  =======  ==================================================

The paper's largest scalability case (n = 300: a profile of 300 grades, a
status of 300 conditions) is inside them. Measured on the 2-core test
machine, a legacy profile of 500 grades costs about 0.7 s of CPU beyond the
command's start, one of 1,000 grades 1.5 s, one of 10,000 grades 11.7 s (15.4 s
through the app's import): the cap refuses it in 0.06 s.

The caps are read from the environment (``ROBETHICHOR_MAX_GRADES`` …) each
time a document is loaded, so an operator raises them for one process and
every process it starts; ``robethichor --max-grades N <command>`` sets the
variable for that command. Domain files are the operator's, not uploads:
they are not capped.

This module is plain Python (no rdflib), so the command line can show the
defaults in ``--help`` without loading the ontology layer.
"""

from __future__ import annotations

import os
import stat
from dataclasses import dataclass, fields
from pathlib import Path

from ._errors import InputError

__all__ = ["ENVIRONMENT", "MAX_INPUT_BYTES", "OPTION", "Limits", "current_limits", "over_cap",
           "read_bounded", "regular_file"]

#: The environment variable that raises (or lowers) each cap.
ENVIRONMENT = {"grades": "ROBETHICHOR_MAX_GRADES",
               "conditions": "ROBETHICHOR_MAX_CONDITIONS",
               "attributes": "ROBETHICHOR_MAX_ATTRIBUTES",
               "triples": "ROBETHICHOR_MAX_TRIPLES"}

#: The command-line option of each cap (``robethichor --max-grades N <command>``).
OPTION = {name: "--max-" + name for name in ENVIRONMENT}


@dataclass(frozen=True, slots=True)
class Limits:
    """The caps of one document (see the module's table)."""

    grades: int = 500
    conditions: int = 500
    attributes: int = 500
    triples: int = 5000


def current_limits() -> Limits:
    """The caps in force: the defaults, each replaced by its environment variable if set."""
    chosen = {}
    for item in fields(Limits):
        variable = ENVIRONMENT[item.name]
        text = os.environ.get(variable, "").strip()
        if not text:
            continue
        if not text.isdigit() or int(text) < 1:
            raise InputError(f"{variable} must be a positive whole number, got {text!r}",
                             term=variable)
        chosen[item.name] = int(text)
    return Limits(**chosen)


def over_cap(source: object, count: int | str, what: str, cap: str, limit: int,
             kind: str) -> InputError:
    """The error for a document over cap ``cap``: it names the cap and how to raise it."""
    return InputError(
        f"{count} {what} in one {kind}, more than the cap of {limit} {cap} (it bounds what one "
        f"upload costs; raise it with robethichor {OPTION[cap]} N or {ENVIRONMENT[cap]}=N)",
        source=None if source is None else str(source), term=OPTION[cap])


def _kind_of(mode: int) -> str | None:
    """What a non-regular file is, in words (None for a regular file)."""
    for test, what in ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a named pipe (FIFO)"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return what
    return None if stat.S_ISREG(mode) else "not a regular file"


def regular_file(path: Path | str, *, mode: int | None = None) -> None:
    """Refuse at once what is not a regular file (``mode``: an ``fstat`` already taken).

    A FIFO with no writer would block ``open`` forever, and ``/dev/zero`` or a
    terminal never ends: both are refused before anything is opened.
    """
    if mode is None:
        try:
            mode = Path(path).stat().st_mode
        except FileNotFoundError:
            raise InputError("no such file", source=path) from None
        except OSError as error:
            raise InputError(f"cannot read file: {error.strerror or error}",
                             source=path) from None
    what = _kind_of(mode)
    if what is not None:
        raise InputError(f"expected a regular file, got {what}", source=path)


#: The most bytes any loader reads from one input (16 MiB: the largest
#: bundled scalability domain is a few hundred KiB, a profile a few dozen).
MAX_INPUT_BYTES = 16 * 1024 * 1024


def read_bounded(path: Path, *, limit: int = MAX_INPUT_BYTES) -> bytes:
    """The bytes of ``path``, reading at most ``limit`` + 1; an ``InputError`` beyond.

    A directory, a missing file or an unreadable one is an ``InputError``
    naming it; so is anything but a regular file (``regular_file``): a named
    pipe, a device, a socket, refused before it is opened. The file is opened
    without blocking, so one swapped for a FIFO after the check still cannot
    hang the read.
    """
    path = Path(path)
    regular_file(path)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
        with os.fdopen(fd, "rb") as stream:
            regular_file(path, mode=os.fstat(stream.fileno()).st_mode)
            data = stream.read(limit + 1)
    except OSError as error:
        raise InputError(f"cannot read file: {error.strerror or error}", source=path) from None
    if len(data) > limit:
        raise InputError(f"larger than {limit} bytes, the limit for one input", source=path)
    if not data.strip():
        raise InputError("the file is empty", source=path)
    return data
