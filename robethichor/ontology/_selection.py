"""Selecting the active context profile and computing the graded set, by SPARQL.

Both run when the context, status or profile change, never per offer. The
weights depend only on the domain, one context profile and the contended
tasks, so they are computed once per (context profile, task set) and kept on
the profile; a context change then costs only the small selection query over
a graph of a few dozen triples (the domain's context hierarchy, the profile's
context profiles and the context's classes).
"""

from __future__ import annotations

from collections.abc import Hashable, Iterable
from dataclasses import dataclass

from rdflib import Graph, URIRef

from robethichor._errors import InvalidInputError
from robethichor._model import Contribution, GradedSet, local_name

from ._domain import Domain
from ._loading import Profile
from ._names import project_names
from ._namespaces import RDF, RDFS
from ._sparql import Triple, construct, scratch, select

__all__ = [
    "ActiveProfile",
    "graded_set_for",
    "select_active_profile",
    "short_name",
    "unweighted",
    "weights_by_single_query",
]


@dataclass(frozen=True, slots=True)
class ActiveProfile:
    """The context profile in force, the class it is bound to and why it was chosen."""

    context_profile: str
    context_class: str
    reason: str


def _selection_graph(profile: Profile) -> Graph:
    cached: Graph | None = profile._cache.get("selection")
    if cached is None:
        cached = scratch()
        for triple in construct("profile_selection", profile.graph,
                                {"profile": URIRef(profile.iri)}):
            cached.add(triple)
        profile._cache["selection"] = cached
    return cached


#: How many selections a profile keeps (per domain, context classes and declared classes).
_MAX_SELECTIONS = 256


def _selected(
    domain: Domain, profile: Profile, classes: tuple[str, ...], declared: frozenset[Triple]
) -> tuple[tuple[str, str], ...]:
    """The (context profile, class) rows of ``active_profile.rq``, kept on the profile.

    The rows depend on the domain's context hierarchy, the profile's context
    profiles, the context's classes and the ``rdfs:subClassOf`` triples the
    context declares (``declared``), never on the context node itself (the
    query reaches it only through the types added here): a robot moving
    between a few places asks the query once per place, and each new context
    a monitor reports costs a look-up. The context node is a fixed stand-in
    for that reason.
    """
    kept: dict[Hashable, tuple[tuple[str, str], ...]] = profile._cache.setdefault("selections", {})
    key = (domain.digest, classes, declared)
    found = kept.get(key)
    if found is not None:
        return found
    ctx_node = URIRef("urn:robethichor:selection:context")
    # One small plain graph (a few dozen triples): a view over the domain and
    # the profile would make every triple pattern ask four graphs.
    view = scratch()
    view += domain.context_hierarchy
    view += _selection_graph(profile)
    for cls in classes:
        view.add((ctx_node, RDF.type, URIRef(cls)))
    for triple in declared:
        view.add(triple)
    rows = select("active_profile", view, {"ctx": ctx_node, "profile": URIRef(profile.iri)})
    found = tuple((str(r.cp), str(r.cls)) for r in rows)  # in the query's order, as reported
    if len(kept) >= _MAX_SELECTIONS:
        kept.clear()
    kept[key] = found
    return found


def short_name(iri: str) -> str:
    """``air:Airport`` for the project's namespaces, the IRI otherwise (for messages).

    The prefix table is ``_names`` (one home); outputs that know the loaded
    domain use ``names_of(domain)``, which adds the prefixes of its files.
    """
    return project_names().short(iri)


_short = short_name


def select_active_profile(
    domain: Domain, profile: Profile, *, ctx: str, classes: Iterable[str], extra: Graph | None,
    context_source: str | None = None,
) -> tuple[ActiveProfile | None, str]:
    """The most specific context profile of ``profile`` for a context of ``classes``.

    Returns ``(None, reason)`` when no context profile applies; raises
    ``InvalidInputError`` naming both when two equally specific ones do.
    """
    classes = tuple(classes)
    declared = frozenset() if extra is None else frozenset(
        extra.triples((None, RDFS.subClassOf, None)))
    rows = _selected(domain, profile, classes, declared)
    names = ", ".join(_short(c) for c in classes) or "none"
    if not rows:
        reason = (
            f"{profile.source}: no context profile for the context's classes ({names}) "
            "or any broader class"
        )
        return None, reason
    if len(rows) > 1:
        found = "; ".join(f"{_short(cp)} (for {_short(cls)})" for cp, cls in rows)
        where = f" ({context_source})" if context_source else ""
        raise InvalidInputError(
            f"{profile.source}: ambiguous active profile: equally specific context profiles "
            f"{found} apply to a context of class {names}{where}"
        )
    cp, cls = rows[0]
    if cls in classes:
        reason = f"the profile's context profile for {_short(cls)}, a class of the context"
    else:
        reason = (
            f"no context profile for {names}; the profile's context profile for "
            f"{_short(cls)}, the most specific broader class, applies"
        )
    return ActiveProfile(cp, cls, reason), reason


def _grades(profile: Profile, cp: str) -> dict[str, int]:
    key = ("grades", cp)
    cached: dict[str, int] | None = profile._cache.get(key)
    if cached is None:
        rows = select("context_profile_grades", profile.graph, {"cp": URIRef(cp)})
        cached = {str(r.d): int(r.value) for r in rows}
        profile._cache[key] = cached
    return cached


def graded_set_for(
    domain: Domain, profile: Profile, active: ActiveProfile, tasks: frozenset[str]
) -> GradedSet:
    """The graded set of ``active`` for ``tasks``, computed once and kept on the profile.

    The weight of a condition c is the sum, over the contended tasks t and
    every disposition d that c (or a broader condition) activates and t
    implicates, of sign(polarity) * grade(d), an ungraded d counting 0
    (SEMANTICS.md). Both halves come from SPARQL: the activation paths once
    per domain, the grades once per context profile; joining them here costs
    a dictionary look-up per activation, where one rdflib query joining both
    graphs took 0.7 s per profile at n = 300 (see condition_weights.rq, the
    single-query form, which the tests check this against).
    """
    key = ("graded", active.context_profile, tasks)
    cached: GradedSet | None = profile._cache.get(key)
    if cached is not None:
        return cached
    grades = _grades(profile, active.context_profile)
    weights = dict.fromkeys(domain.conditions, 0)
    contributions: dict[str, list[Contribution]] = {}
    for task in sorted(tasks):
        for cond, _impl, disposition, sign in domain.activation_paths.get(task, ()):
            grade = grades.get(disposition)
            weights[cond] = weights.get(cond, 0) + (0 if grade is None else sign * grade)
            contributions.setdefault(cond, []).append(
                Contribution(task=task, disposition=disposition, grade=grade, sign=sign)
            )
    result = GradedSet(
        weights=weights,
        tasks=tasks,
        profile=active.context_profile,
        context_class=active.context_class,
        contributions={
            c: tuple(sorted(v, key=lambda x: (x.task, local_name(x.disposition))))
            for c, v in contributions.items()
        },
        labels=dict(domain.labels),
    )
    profile._cache[key] = result
    return result


def weights_by_single_query(
    domain: Domain, profile: Profile, context_profile: str, tasks: frozenset[str]
) -> dict[str, int]:
    """The same weights from one SPARQL query over domain and profile (for checking)."""
    weights = dict.fromkeys(domain.conditions, 0)
    for row in select("condition_weights", [domain.graph, profile.graph],
                      {"cp": URIRef(context_profile)}):
        if str(row.task) in tasks:
            weights[str(row.cond)] = weights.get(str(row.cond), 0) + int(row.value)
    return weights


def unweighted(domain: Domain, tasks: frozenset[str]) -> GradedSet:
    """The graded set without an active profile: every known condition weighs 0."""
    return GradedSet(
        weights=dict.fromkeys(domain.conditions, 0), tasks=tasks, labels=dict(domain.labels)
    )
