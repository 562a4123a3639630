"""The app's forms as RDF documents, handed to the agent exactly as an upload would be.

A saved form becomes a Turtle document (profile, status or observations)
that goes through ``Agent.upload``: the same loading, SHACL validation and
rules as ``PUT /profile`` and friends, and the same guarantee that a rejected
document leaves the previous one in force. The nodes the app mints carry the
position of the form control in their IRI, so a SHACL violation on a node
is shown next to the control it came from.
"""

from __future__ import annotations

import json
import re
from collections.abc import Mapping, Sequence
from datetime import datetime
from typing import TYPE_CHECKING

from rdflib import RDF, XSD, Graph, Literal, URIRef

from robethichor.ontology import RE

from ._terms import Attribute, DomainTerms, natural_key

if TYPE_CHECKING:
    from robethichor.ontology import Observations, Profile, Violation

__all__ = [
    "TOKEN",
    "StatusRow",
    "control_of",
    "observations_document",
    "plain",
    "profile_document",
    "profile_grades",
    "profile_json",
    "status_document",
    "trip_values",
    "violations_of",
]


def _base(agent_name: str, kind: str) -> str:
    return f"urn:robethichor:app:{agent_name}:{kind}#"


def user_iri(agent_name: str) -> URIRef:
    """The user the app speaks for on this robot (one user per robot)."""
    return URIRef(f"urn:robethichor:app:{agent_name}:user")


def _turtle(graph: Graph) -> bytes:
    graph.bind("re", RE)
    return graph.serialize(format="turtle").encode()


# -- the profile --------------------------------------------------------------------------


def profile_grades(profile: Profile | None) -> dict[tuple[str, str], int]:
    """``(context class, disposition) -> grade`` of a loaded profile (empty for none)."""
    if profile is None:
        return {}
    graph = profile.graph
    out: dict[tuple[str, str], int] = {}
    for cp in graph.objects(URIRef(profile.iri), RE.hasContextProfile):
        cls = graph.value(cp, RE.forContextClass)
        if cls is None:
            continue
        for grade in graph.objects(cp, RE.hasGrade):
            disposition = graph.value(grade, RE.gradedDisposition)
            value = graph.value(grade, RE.gradeValue)
            if disposition is not None and value is not None:
                out[(str(cls), str(disposition))] = int(str(value))  # as written
    return out


def profile_document(agent_name: str, terms: DomainTerms,
                     grades: Mapping[tuple[int, int], str]) -> bytes:
    """Turtle for the grades of the form (``(class index, disposition index) -> value``).

    A value that is not an integer is written as a string literal, so SHACL
    (not this function) says what is wrong with it, next to its control.
    """
    ns = _base(agent_name, "profile")
    graph = Graph()
    profile = URIRef(ns + "profile")
    graph.add((profile, RDF.type, RE.EthicalProfile))
    graph.add((profile, RE.profileOf, user_iri(agent_name)))
    graph.add((user_iri(agent_name), RDF.type, RE.User))
    classes = terms.context_classes
    by_class: dict[int, list[tuple[int, str]]] = {}
    for (ci, di), value in sorted(grades.items()):
        by_class.setdefault(ci, []).append((di, value))
    for ci, rows in by_class.items():
        cp = URIRef(f"{ns}cp-{ci}")
        graph.add((profile, RE.hasContextProfile, cp))
        graph.add((cp, RDF.type, RE.ContextProfile))
        graph.add((cp, RE.forContextClass, URIRef(classes[ci].iri)))
        for di, value in rows:
            grade = URIRef(f"{ns}g-{ci}-{di}")
            graph.add((cp, RE.hasGrade, grade))
            graph.add((grade, RDF.type, RE.Grade))
            graph.add((grade, RE.gradedDisposition, URIRef(terms.dispositions[di])))
            text = value.strip()
            literal = (Literal(int(text), datatype=XSD.integer)
                       if re.fullmatch(r"-?\d{1,9}", text) else Literal(text))
            graph.add((grade, RE.gradeValue, literal))
    return _turtle(graph)


def profile_json(profile: Profile, terms: DomainTerms) -> str:
    """The profile as the paper's ``ethic_profiles.json``: context name -> disposition -> grade."""
    domain = terms.domain
    out: dict[str, dict[str, int]] = {}
    for (cls, disposition), value in profile_grades(profile).items():
        context = domain.legacy_name(cls) or re.split(r"[#/]", cls)[-1]
        name = domain.legacy_name(disposition) or re.split(r"[#/]", disposition)[-1]
        out.setdefault(context, {})[name] = value
    ordered = {c: dict(sorted(g.items(), key=lambda kv: natural_key(kv[0])))
               for c, g in sorted(out.items())}
    return json.dumps(ordered, indent=2)


# -- the status ---------------------------------------------------------------------------


class StatusRow:
    """One condition of the status form as the user left it."""

    def __init__(self, index: int, *, holds: bool, refused: bool, disclosable: bool,
                 order: int | None) -> None:
        self.index = index
        self.holds = holds
        self.refused = refused  # an explicit "no": wins over any rule
        self.disclosable = disclosable
        self.order = order


def status_document(agent_name: str, terms: DomainTerms, rows: Sequence[StatusRow]) -> bytes:
    """Turtle for the status form: true conditions in disclosure order, "no"s as holds false."""
    ns = _base(agent_name, "status")
    graph = Graph()
    status = URIRef(ns + "status")
    user = user_iri(agent_name)
    graph.add((status, RDF.type, RE.UserStatus))
    graph.add((status, RE.statusOf, user))
    graph.add((user, RDF.type, RE.User))
    conditions = terms.conditions
    true_rows = sorted((r for r in rows if r.holds and not r.refused),
                       key=lambda r: (r.order if r.order is not None else 10**6, r.index))
    for position, row in enumerate(true_rows, start=1):
        node = URIRef(f"{ns}a-{row.index}")
        graph.add((status, RE.hasAssertion, node))
        graph.add((node, RDF.type, RE.ConditionAssertion))
        graph.add((node, RE.condition, URIRef(conditions[row.index].iri)))
        graph.add((node, RE.holds, Literal(True)))
        graph.add((node, RE.disclosable, Literal(row.disclosable)))
        graph.add((node, RE.disclosureOrder, Literal(position, datatype=XSD.integer)))
    for row in rows:
        if row.refused:
            node = URIRef(f"{ns}a-{row.index}")
            graph.add((status, RE.hasAssertion, node))
            graph.add((node, RDF.type, RE.ConditionAssertion))
            graph.add((node, RE.condition, URIRef(conditions[row.index].iri)))
            graph.add((node, RE.holds, Literal(False)))
    return _turtle(graph)


# -- the trip -----------------------------------------------------------------------------


def _local_time(text: str) -> datetime:
    """A ``datetime-local`` value in the robot's time zone (the robot stands at the airport)."""
    return datetime.fromisoformat(text).astimezone().replace(microsecond=0)


def observations_document(agent_name: str, attributes: Sequence[Attribute],
                          values: Mapping[int, str], *, now: datetime | None = None
                          ) -> tuple[bytes, dict[int, str]]:
    """Turtle for the trip form, observed now; and the fields whose value cannot be read."""
    ns = _base(agent_name, "trip")
    graph = Graph()
    here = URIRef(ns + "context")
    moment = (now or datetime.now().astimezone()).replace(microsecond=0)
    graph.add((here, RE.observedAt, Literal(moment.isoformat(), datatype=XSD.dateTime)))
    bad: dict[int, str] = {}
    for index, attribute in enumerate(attributes):
        raw = values.get(index, "").strip()
        kind = attribute.input_type
        if kind == "checkbox":
            graph.add((here, URIRef(attribute.iri), Literal(raw == "on")))
            continue
        if not raw:
            continue
        try:
            if kind == "datetime-local":
                literal = Literal(_local_time(raw).isoformat(), datatype=XSD.dateTime)
            elif kind == "number":  # a number's range is numeric (``input_type``)
                literal = Literal(raw, datatype=URIRef(attribute.range) if attribute.range
                                  else None)
                if literal.value is None or isinstance(literal.value, str):
                    raise ValueError(raw)
            elif attribute.range:
                literal = Literal(raw, datatype=URIRef(attribute.range))
            else:
                literal = Literal(raw)
        except ValueError:
            bad[index] = raw
            continue
        graph.add((here, URIRef(attribute.iri), literal))
    return _turtle(graph), bad


def trip_values(observations: Observations | None,
                attributes: Sequence[Attribute]) -> dict[int, str]:
    """The trip form's values from the robot's current observations (for redisplay)."""
    if observations is None:
        return {}
    graph = observations.graph
    out: dict[int, str] = {}
    for index, attribute in enumerate(attributes):
        value = next(iter(graph.objects(None, URIRef(attribute.iri))), None)
        if value is None:
            continue
        # Only a literal has a Python value besides its text (an IRI's is its text).
        python = value.toPython() if isinstance(value, Literal) else str(value)
        if attribute.input_type == "checkbox":
            out[index] = "on" if python is True else ""
        elif attribute.input_type == "datetime-local":
            moment = python
            out[index] = (moment.astimezone().strftime("%Y-%m-%dT%H:%M")
                          if isinstance(moment, datetime) else str(value))
        else:
            out[index] = str(value)
    return out


# -- violations ---------------------------------------------------------------------------


def violations_of(error: Exception) -> list[Violation]:
    """The SHACL violations an upload was refused with (none for a parse error)."""
    report = getattr(error, "report", None)  # only an InvalidInputError carries a report
    found: list[Violation] = getattr(report, "violations", [])
    return [v for v in found if v.severity == "Violation"]


def control_of(focus: str, agent_name: str, kind: str) -> str | None:
    """The form control a violation's focus node came from (``g-1-4``, ``a-7``), if any."""
    ns = _base(agent_name, kind)
    if not focus.startswith(ns):
        return None
    local = focus[len(ns):]
    return local if re.fullmatch(r"(g-\d+-\d+|cp-\d+|a-\d+)", local) else None


#: An IRI or a prefixed name in a message.
TOKEN = re.compile(r"urn:robethichor:[^\s,;()\"]+|https?://[^\s,;()\"]+"
                   r"|\b[a-z][\w-]*:[A-Za-z_][\w.-]*")


def plain(message: str, terms: DomainTerms, agent_name: str, lang: str) -> str:
    """``message`` with the terms it names replaced by their labels (no IRIs on screen)."""

    def word(match: re.Match[str]) -> str:
        token = match.group(0).rstrip(".:")
        tail = match.group(0)[len(token):]
        for kind in ("profile", "status", "trip"):
            control = control_of(token, agent_name, kind)
            if control is None:
                continue
            parts = control.split("-")
            if parts[0] == "g":
                ci, di = int(parts[1]), int(parts[2])
                return (f'"{terms.description(terms.dispositions[di], lang)}" '
                        f"({terms.label(terms.context_classes[ci].iri, lang)})") + tail
            if parts[0] == "cp":
                return terms.label(terms.context_classes[int(parts[1])].iri, lang) + tail
            return terms.label(terms.conditions[int(parts[1])].iri, lang) + tail
        if token.startswith("urn:robethichor:"):
            return "" + tail
        iri = token
        if not token.startswith(("http://", "https://")):
            try:
                iri = str(terms.graph.namespace_manager.expand_curie(token))
            except (ValueError, TypeError):
                return match.group(0)
        return terms.label(iri, lang) + tail

    return TOKEN.sub(word, message)
