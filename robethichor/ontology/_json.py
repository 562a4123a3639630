"""Reading JSON strictly: duplicate keys, huge integers, numbers that are not finite and deep
nesting are refused by name, never silently kept or crashed on.

The paper's ROS files (``_legacy``) and JSON-LD documents (``_parse``) are
both read here; this module knows nothing of RDF. Time and memory are bounded
by the input: ``parse_int`` refuses digit strings Python would refuse to
convert, and the depth check is iterative.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

from robethichor._errors import InputError

__all__ = ["MAX_DEPTH", "load_json", "other_format_hint"]

#: The deepest nesting of a JSON or JSON-LD document (a profile needs 3).
MAX_DEPTH = 64

#: Python refuses to convert longer digit strings to int (sys.int_info).
_MAX_DIGITS = 4300


class _DuplicateKey(ValueError):
    def __init__(self, key: str) -> None:
        super().__init__(key)
        self.key = key


class _HugeInteger(ValueError):
    def __init__(self, digits: int) -> None:
        super().__init__(digits)
        self.digits = digits


class _NotFinite(ValueError):
    def __init__(self, text: str) -> None:
        super().__init__(text)
        self.text = text


def _no_constant(text: str) -> float:
    """``NaN``, ``Infinity``, ``-Infinity``: Python reads them; JSON has no such number."""
    raise _NotFinite(text)


def _finite_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):  # 1e400 reads as inf
        raise _NotFinite(text)
    return value


def _no_duplicates(pairs: list[tuple[str, object]]) -> dict[str, object]:
    seen: dict[str, object] = {}
    for key, value in pairs:
        if key in seen:
            raise _DuplicateKey(key)
        seen[key] = value
    return seen


def _bounded_int(text: str) -> int:
    if len(text.lstrip("-")) > _MAX_DIGITS:
        raise _HugeInteger(len(text.lstrip("-")))
    return int(text)


def _depth(value: object, source: str | Path) -> None:
    """Refuse nesting deeper than ``MAX_DEPTH`` (iteratively: no recursion to exhaust)."""
    stack = [(value, 1)]
    while stack:
        node, depth = stack.pop()
        if depth > MAX_DEPTH:
            raise InputError(f"nested deeper than {MAX_DEPTH} levels", source=source)
        if isinstance(node, dict):
            stack.extend((v, depth + 1) for v in node.values())
        elif isinstance(node, list):
            stack.extend((v, depth + 1) for v in node)


def other_format_hint(text: str, *, expected: str) -> str:
    """``: the file holds JSON ...`` when a document is plainly of another format, else "".

    The commonest unreadable file is one in the wrong format for its name
    (JSON saved as .ttl, Turtle as .jsonld): the parser's complaint about its
    first character does not say so.
    """
    # Leading comment lines are Turtle's (JSON has none): skip them to the first statement.
    start = re.sub(r"\A(?:[\ufeff \t\r\n]*#[^\n]*(?:\n|\Z))*", "", text).lstrip("\ufeff \t\r\n")
    # A JSON list opens with [{, [", [[ or a number; Turtle's [ opens a blank node.
    if expected != "JSON" and re.match(r'\{|\[\s*[{\["\d-]', start):
        return (": the file holds JSON (JSON-LD is read from a .jsonld file, the paper's "
                "JSON from a .json file)")
    if expected != "Turtle" and re.match(r"(?i)(@prefix|@base|prefix\s|base\s|<(?![?!]|rdf:))",
                                          start):
        return ": the file holds Turtle (read from a .ttl file)"
    return ""


def load_json(text: str, source: str | Path) -> object:
    """Parse JSON ``text`` named ``source``: duplicate keys, huge integers, numbers that are
    not finite (``NaN``, ``Infinity``, ``1e400``) and deep nesting refused.

    Duplicate keys are an error rather than silently keeping the last value:
    the ROS files are hand-edited and a repeated condition would lose data.
    """
    try:
        data = json.loads(text, object_pairs_hook=_no_duplicates, parse_int=_bounded_int,
                          parse_float=_finite_float, parse_constant=_no_constant)
    except _NotFinite as number:
        shown = number.text if len(number.text) <= 40 else number.text[:40] + "..."
        raise InputError(f"{shown} is not a finite number (JSON numbers must be finite)",
                         source=source, term=shown) from None
    except _DuplicateKey as dup:
        raise InputError(f"key {dup.key!r} appears twice", source=source, term=dup.key) from None
    except _HugeInteger as huge:
        raise InputError(f"an integer of {huge.digits} digits (at most {_MAX_DIGITS})",
                         source=source) from None
    except json.JSONDecodeError as error:
        hint = other_format_hint(error.doc, expected="JSON")
        raise InputError(
            f"malformed JSON: {error.msg} (column {error.colno}){hint}", source=source,
            line=error.lineno,
        ) from None
    except RecursionError:
        raise InputError(f"nested deeper than {MAX_DEPTH} levels", source=source) from None
    _depth(data, source)
    return data
