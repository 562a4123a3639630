"""The outcome of a validation as plain frozen values: ``Violation`` and ``ValidationReport``.

Every check of the package reports in these: the SHACL run (``_validation``),
the warnings about the paper's JSON that SHACL cannot see (``_legacy``: a
list entry given twice), and the closed-vocabulary check (``_vocabulary``).
They live below all three, so each reports without importing another; the
command line prints them and ``InvalidInputError`` carries them, so no caller
has to read a SHACL results graph.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

from ._namespaces import PREFIXES

__all__ = ["ValidationReport", "Violation", "compact", "sort_key"]

_SEVERITY_ORDER = {"Violation": 0, "Warning": 1, "Info": 2}

# The project's prefix table (``_namespaces.PREFIXES``), longest namespace
# first so that no prefix swallows a longer one.
_COMPACT = sorted(((str(ns), f"{prefix}:") for prefix, ns in PREFIXES),
                  key=lambda pair: -len(pair[0]))


@dataclass(frozen=True)
class Violation:
    """One SHACL result: the offending ``focus`` term, what was wrong and where.

    ``constraint`` is the local name of the SHACL constraint component
    (``"DatatypeConstraintComponent"``, ``"SPARQLConstraintComponent"``, ...);
    ``message`` names the term and what was expected; ``severity`` is
    ``"Violation"``, ``"Warning"`` or ``"Info"``; ``focus_short`` and
    ``value_short`` are the two terms as messages write them.
    """

    focus: str
    path: str | None
    value: str | None
    constraint: str
    message: str
    shape: str | None
    severity: str
    #: ``focus`` and ``value`` written with the prefixes of the loaded files
    #: (``museum:d_quiet``, ``:g-quiet``), when the loader knew them.
    focus_short: str | None = None
    value_short: str | None = None


@dataclass(frozen=True)
class ValidationReport:
    """The outcome of one validation: ``conforms`` is false iff some result is a Violation.

    ``warnings`` and ``errors`` split the results by severity (an ``sh:Info``
    counts with the warnings).
    """

    conforms: bool
    violations: tuple[Violation, ...]

    @property
    def errors(self) -> tuple[Violation, ...]:
        return tuple(v for v in self.violations if v.severity == "Violation")

    @property
    def warnings(self) -> tuple[Violation, ...]:
        return tuple(v for v in self.violations if v.severity != "Violation")

    def text(self, *, source: str | None = None) -> str:
        """A readable report, one line per result: ``[source: ]term — constraint — message``."""
        if not self.violations:
            return f"{source}: conforms" if source else "conforms"
        prefix = f"{source}: " if source else ""
        lines = []
        for v in self.violations:
            marker = "" if v.severity == "Violation" else f"[{v.severity.lower()}] "
            focus = v.focus_short or compact(v.focus)
            lines.append(f"{prefix}{marker}{focus} — {v.constraint} — {v.message}")
        return "\n".join(lines)

    # object: JSON values (bools, strings, None, lists of dicts), read by json.dumps only
    def as_json(self) -> dict[str, object]:
        """A JSON-ready object: ``{"conforms": bool, "violations": [{...}, ...]}``."""
        return {"conforms": self.conforms, "violations": [asdict(v) for v in self.violations]}


def compact(text: str) -> str:
    """``text`` with the project's namespaces written as prefixes (``re:``, ``air:``, ...)."""
    for namespace, prefix in _COMPACT:
        text = text.replace(namespace, prefix)
    return text


def sort_key(v: Violation) -> tuple[int, str, str, str, str, str]:
    """Severity, focus term, constraint, path, value, message: two runs print the same report."""
    return (
        _SEVERITY_ORDER.get(v.severity, 3),
        v.focus,
        v.constraint,
        v.path or "",
        v.value or "",
        v.message,
    )
