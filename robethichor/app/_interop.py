"""Which vocabularies met in a negotiation, and what our robot read in its own, in plain words.

A negotiation record keeps the ontologies both robots named in their signed
handshakes (``ontologies``, ``peer_ontologies``) and how our robot read the
contended tasks of another vocabulary (``translations``; docs/interop.md).
The user sees the difference, not the lists: "ben-robot speaks hospital 2.0,
your robot hospital 1.0", because the shared core and the same versions say
nothing. The peer's offered conditions are not in the record (records stay
redacted), so only what the record holds is said; nothing here reads the
ontologies again, and no IRI is shown unless the user opens the full lists.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterable
from pathlib import PurePath
from typing import Any

from robethichor._model import NOT_UNDERSTOOD

from ._terms import DomainTerms

__all__ = ["interop_view", "own_vocabulary"]

#: The relations of an exact reading (docs/interop.md, step 2); any other reading is narrower.
_EXACT = ("exactMatch", "equivalentClass", "sameAs")


def _segments(iri: str) -> list[str]:
    path = re.sub(r"^[a-z]+://[^/]+/?", "", iri).strip("/#")
    return [s for s in re.split(r"[/#]", path) if s]


def _names(iris: Iterable[str]) -> dict[str, str]:
    """A short name per ontology: its last segment, its whole path where two would clash."""
    iris = sorted(set(iris))
    last = {i: (_segments(i) or [i])[-1] for i in iris}
    clash = {n for n in last.values() if list(last.values()).count(n) > 1}
    return {i: " ".join(_segments(i)) if last[i] in clash else last[i] for i in iris}


def _version(ontology: str, version: str | None) -> str:
    """"2.0" of ``.../hospital/2.0``: the version IRI's part after the ontology's own."""
    if not version:
        return ""
    rest = version[len(ontology):] if version.startswith(ontology) else version
    return (_segments(rest) or [rest])[-1]


def _readable(iri: str, terms: DomainTerms, lang: str) -> str:
    """Its label in our ontologies, else its local name in words (``liftRide``: lift ride)."""
    label = terms.label(iri, lang)
    return re.sub(r"(?<=[a-z])(?=[A-Z])", " ", label).lower() if label == _local(iri) else label


def _local(iri: str) -> str:
    return re.split(r"[#/]", iri)[-1].replace("_", " ")


def _where(source: str | None, t: Callable[..., str]) -> str:
    if not source:
        return ""
    path, _, line = source.rpartition(":")
    if not line.isdigit():
        return t("interop.where.file", file=PurePath(source).name)
    return t("interop.where", file=PurePath(path).name, line=line)


def _speaks(record: dict[str, Any], t: Callable[..., str]) -> list[str]:
    mine = {o["ontology"]: o.get("version") for o in record.get("ontologies", ())}
    theirs = {o["ontology"]: o.get("version") for o in record.get("peer_ontologies", ())}
    peer = record["peer"]
    if not theirs:
        return [t("interop.peer_silent", peer=peer)]
    if mine == theirs:
        return [t("interop.same", peer=peer)]
    # An ontology both speak is named among the others shown; one only the peer speaks
    # among all, so Acme's "airport" is not taken for our own.
    differ = [i for i in sorted(set(mine) & set(theirs)) if mine[i] != theirs[i]]
    names = {**_names([*mine, *theirs]), **_names(differ)}

    def said(iri: str, version: str | None) -> str:
        return " ".join(p for p in (names[iri], _version(iri, version)) if p)

    lines = [t("interop.versions", peer=peer, theirs=said(i, theirs[i]),
               mine=_version(i, mine[i]) or names[i]) for i in differ]
    only = [said(i, theirs[i]) for i in sorted(set(theirs) - set(mine))]
    if only:
        lines.append(t("interop.peer_only", peer=peer, what=", ".join(only)))
    return lines or [t("interop.same", peer=peer)]


def _read(entry: dict[str, Any], record: dict[str, Any], terms: DomainTerms, lang: str,
          t: Callable[..., str]) -> str:
    kind = "task" if entry.get("kind") == "task" else "condition"
    offered = _readable(str(entry["offered"]), terms, lang)
    via = str(entry.get("via") or "")
    if entry.get("understood_as") is None or via == NOT_UNDERSTOOD:
        return t(f"interop.not_understood.{kind}", peer=record["peer"], offered=offered)
    how = "exact" if via.endswith(_EXACT) else "narrower"
    return t(f"interop.read.{kind}", peer=record["peer"], offered=offered,
             own=terms.label(str(entry["understood_as"]), lang),
             how=t(f"interop.how.{how}") + _where(entry.get("source"), t))


def _all(items: Iterable[dict[str, Any]]) -> list[str]:
    return [f"{o['ontology']} ({o['version']})" if o.get("version") else o["ontology"]
            for o in items]


def interop_view(record: dict[str, Any], terms: DomainTerms, lang: str, t: Callable[..., str]
                 ) -> dict[str, Any] | None:
    """The record's vocabularies and readings for ``_interop.html`` (None: it names none)."""
    if not record.get("ontologies") and not record.get("translations"):
        return None  # a ros-compat record, or one from before robots named their ontologies
    return {
        "speaks": _speaks(record, t),
        "read": [_read(e, record, terms, lang, t) for e in record.get("translations", ())],
        "mine": _all(record.get("ontologies", ())),
        "theirs": _all(record.get("peer_ontologies", ())),
    }


def own_vocabulary(ontologies: Iterable[dict[str, Any]], terms: DomainTerms, lang: str
                   ) -> list[str]:
    """What this robot speaks (``/health``'s ``ontologies``), by the ontologies' own labels."""
    iris = [o["ontology"] for o in ontologies]
    names = _names(iris)
    out = []
    for o in ontologies:
        label = terms.label(o["ontology"], lang)
        name = names[o["ontology"]] if label == _local(o["ontology"]) else label
        version = _version(o["ontology"], o.get("version"))
        out.append(name if not version or version in name else f"{name} {version}")
    return out
