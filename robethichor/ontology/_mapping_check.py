"""``validate --mapping``: what can be wrong with a mapping set, checked against a domain.

A mapping set is written once and used by every robot that meets the other
vocabulary, so its mistakes travel far and show only as a negotiation that
went the wrong way. Four are checked, against the ontologies given with it
(give both sides' ontologies to check both sides):

* **a missing class**: a term of a namespace the loaded ontologies declare
  terms in, which none of them declares (a typo, or a class the new version
  dropped), with the closest declared term by spelling;
* **unknown terms**: a row neither of whose terms the loaded ontologies
  declare: no robot with these ontologies can ever use it;
* **a cycle**: terms each strictly narrower than the next and back again
  (``a skos:broadMatch b``, ``b skos:broadMatch a``), which makes them all
  one class: say so with ``skos:exactMatch``;
* **conflicting exact matches**: two different declared classes of one
  namespace that exact matches make the same (``x ≡ a``, ``x ≡ b``), so a
  receiver could read ``x`` as either.

Rows the translation does not use (loose matches, negated rows) are listed
as warnings. Each problem names the file and line of a row behind it.
"""

from __future__ import annotations

import difflib
from collections import defaultdict
from dataclasses import dataclass

from ._domain import Domain
from ._mapping import MappingSet, Row
from ._namespaces import OWL, RDF, RDFS, SKOS, namespace_of

__all__ = ["MappingProblem", "check_mappings"]

_EXACT = {str(OWL.equivalentClass), str(OWL.sameAs), str(SKOS.exactMatch)}
_UP = {str(RDFS.subClassOf), str(SKOS.broadMatch)}  # subject narrower than object


@dataclass(frozen=True)
class MappingProblem:
    """One finding: ``kind`` is missing-class, unknown-terms, cycle, conflict or skipped."""

    kind: str
    where: str
    message: str
    severity: str = "error"

    def as_json(self) -> dict[str, str]:
        return {"kind": self.kind, "where": self.where, "message": self.message,
                "severity": self.severity}


def _declared(domain: Domain) -> set[str]:
    graph = domain.graph
    out = {str(s) for s in graph.subjects(RDF.type, None)}
    out |= {str(s) for s in graph.subjects(RDFS.subClassOf, None)}
    return out | set(domain.conditions) | set(domain.tasks)


def check_mappings(domain: Domain, mappings: MappingSet) -> list[MappingProblem]:
    """Every problem of ``mappings`` against ``domain``, errors first, in file order."""
    declared = _declared(domain)
    namespaces = {namespace_of(t) for t in declared}
    problems: list[MappingProblem] = []
    for row in mappings.rows:
        problems += _row_problems(row, declared, namespaces)
    problems += _cycles(mappings)
    problems += _conflicts(mappings, declared)
    problems += [MappingProblem("skipped", where, f"not used to translate: {why}", "warning")
                 for where, why in mappings.skipped]
    return sorted(problems, key=lambda p: p.severity != "error")


def _row_problems(row: Row, declared: set[str], namespaces: set[str]) -> list[MappingProblem]:
    out = []
    for term in (row.subject, row.object):
        ns = namespace_of(term)
        if term not in declared and ns in namespaces:
            near = difflib.get_close_matches(term, [t for t in declared if t.startswith(ns)],
                                             n=1, cutoff=0.6)
            hint = f"; did you mean {near[0]}?" if near else ""
            out.append(MappingProblem(
                "missing-class", row.where,
                f"{term} is not declared by the loaded ontologies, though {ns} is one of "
                f"their namespaces ({row.via} {_other(row, term)}){hint}"))
    if row.subject not in declared and row.object not in declared and not out:
        out.append(MappingProblem(
            "unknown-terms", row.where,
            f"neither {row.subject} nor {row.object} is a term of the loaded ontologies: no "
            "robot with them can use this mapping (give the ontology of either side with "
            "--domain)"))
    return out


def _other(row: Row, term: str) -> str:
    return row.object if term == row.subject else row.subject


def _cycles(mappings: MappingSet) -> list[MappingProblem]:
    """Strongly connected groups of the narrower-than graph that hold a strict step."""
    edges: dict[str, set[str]] = defaultdict(set)
    strict: list[tuple[str, str, Row]] = []
    for row in mappings.rows:
        s, p, o = row.subject, row.predicate, row.object
        if p in _EXACT:
            edges[s].add(o)
            edges[o].add(s)
        elif p in _UP:
            edges[s].add(o)
            strict.append((s, o, row))
        else:  # skos:narrowMatch: the object is narrower
            edges[o].add(s)
            strict.append((o, s, row))
    group = _components(edges)
    seen: set[int] = set()
    out = []
    for lower, upper, row in strict:
        g = group.get(lower)
        if g is not None and g == group.get(upper) and g not in seen:
            seen.add(g)
            members = sorted(t for t, k in group.items() if k == g)
            out.append(MappingProblem(
                "cycle", row.where,
                f"a cycle of narrower matches: {', '.join(members)} are each narrower than "
                "another and back again, so they are one class; say so with skos:exactMatch"))
    return out


def _components(edges: dict[str, set[str]]) -> dict[str, int]:
    """Tarjan's strongly connected components, iteratively (a long chain must not recurse)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    group: dict[str, int] = {}
    counter = 0
    for root in sorted(edges):
        if root in index:
            continue
        work = [(root, iter(sorted(edges.get(root, ()))))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = counter
                    counter += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(edges.get(child, ())))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                parent = work[-1][0]
                low[parent] = min(low[parent], low[node])
            if low[node] == index[node]:
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    group[member] = index[node]
                    if member == node:
                        break
    return group


def _conflicts(mappings: MappingSet, declared: set[str]) -> list[MappingProblem]:
    """Exact-match groups holding two declared terms of one namespace."""
    parent: dict[str, str] = {}

    def find(x: str) -> str:
        parent.setdefault(x, x)
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    first: dict[str, Row] = {}
    for row in mappings.rows:
        if row.predicate in _EXACT:
            a, b = find(row.subject), find(row.object)
            parent[a] = b
    for row in mappings.rows:
        if row.predicate in _EXACT:
            first.setdefault(find(row.subject), row)
    members: dict[str, list[str]] = defaultdict(list)
    for term in list(parent):
        members[find(term)].append(term)
    out = []
    for root, terms in sorted(members.items()):
        by_ns: dict[str, list[str]] = defaultdict(list)
        for term in sorted(terms):
            if term in declared:
                by_ns[namespace_of(term)].append(term)
        for ns_terms in by_ns.values():
            if len(ns_terms) > 1:
                others = [t for t in sorted(terms) if t not in ns_terms]
                through = f" (through {', '.join(others)})" if others else ""
                out.append(MappingProblem(
                    "conflict", first[root].where,
                    f"conflicting exact matches: {' and '.join(ns_terms)} are different "
                    f"classes of one ontology, but exact matches make them the same{through}"))
    return out
