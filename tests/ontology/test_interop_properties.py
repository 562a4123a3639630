"""Property tests of translation (docs/interop.md), over random vocabularies and mappings.

* A translation never makes a condition weigh more than its most specific
  understood class would: an exact reading weighs exactly its own class, a
  narrower reading no more than any nearest own class it is narrower than.
* A private condition is never disclosed because of a mapping: the sender's
  offers do not depend on anyone's mappings.
* Exact mappings are symmetric in effect: one file of exact matches lets each
  robot read the other's term as its own counterpart, whichever way a row is
  written.
"""

from __future__ import annotations

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rdflib import Graph, URIRef

from robethichor import GradedSet, StatusCondition
from robethichor.negotiation import Party, negotiate
from robethichor.ontology import Domain, MappingSet, Translator
from robethichor.ontology._mapping import Row
from robethichor.ontology._namespaces import OWL, RDF, RDFS, RE, SKOS

OWN = "https://example.org/own#"
PEER = "https://example.org/peer#"
RELATION = {"exact": SKOS.exactMatch, "equivalent": OWL.equivalentClass,
            "broad": SKOS.broadMatch, "narrow": SKOS.narrowMatch, "sub": RDFS.subClassOf}
SETTINGS = settings(max_examples=60, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow])


def _domain(parents: list[int], ns: str = OWN) -> Domain:
    """Conditions c0..cN; ``parents[i]`` is c_i's broader condition (-1: none)."""
    graph = Graph()
    for i, parent in enumerate(parents):
        node = URIRef(f"{ns}c{i}")
        graph.add((node, RDF.type, OWL.Class))
        graph.add((node, RDFS.subClassOf,
                   RE.StatusCondition if parent < 0 else URIRef(f"{ns}c{parent}")))
    return Domain(graph)


@st.composite
def worlds(draw):  # type: ignore[no-untyped-def]
    n = draw(st.integers(1, 6))
    parents = [draw(st.integers(-1, i - 1)) for i in range(n)]
    foreign = draw(st.integers(1, 4))
    edges = draw(st.lists(st.tuples(
        st.integers(0, foreign - 1), st.sampled_from(sorted(RELATION)),
        st.booleans(), st.integers(0, max(n, foreign) - 1), st.booleans()), max_size=8))
    weights = draw(st.lists(st.integers(-6, 6), min_size=n, max_size=n))
    return parents, foreign, edges, weights


def _mappings(rows: list[tuple[str, URIRef, str]]) -> MappingSet:
    mappings = MappingSet()
    for number, (s, p, o) in enumerate(rows, 1):
        mappings.add(Row(s, str(p), o, "test", "mapping", number))
    return mappings


def _rows(parents: list[int], edges: list) -> list[tuple[str, URIRef, str]]:  # type: ignore[type-arg]
    rows = []
    for f, relation, to_own, k, reverse in edges:
        source = f"{PEER}f{f}"
        target = f"{OWN}c{k % len(parents)}" if to_own else f"{PEER}f{k}"
        if target == source:
            continue
        s, o = (target, source) if reverse else (source, target)
        rows.append((s, RELATION[relation], o))
    return rows


def _reach(rows: list, own: set[str], start: str, steps: set[str]) -> set[str]:  # type: ignore[type-arg]
    """Own terms reachable from ``start`` by ``steps`` (an oracle written from the rows)."""
    def moves(node: str):  # type: ignore[no-untyped-def]
        for s, p, o in rows:
            for here, there, forward in ((s, o, True), (o, s, False)):
                if here != node:
                    continue
                if p in (SKOS.exactMatch, OWL.equivalentClass):
                    kind = "exact"
                elif p in (SKOS.broadMatch, RDFS.subClassOf):
                    kind = "up" if forward else "down"
                else:
                    kind = "down" if forward else "up"
                if kind in steps:
                    yield there

    found, seen, todo = set(), {start}, [start]
    while todo:
        node = todo.pop()
        for other in moves(node):
            if other in own:
                found.add(other)
            elif other not in seen:
                seen.add(other)
                todo.append(other)
    return found


@SETTINGS
@given(worlds())
def test_a_translation_never_weighs_more_than_its_most_specific_class(world) -> None:  # type: ignore[no-untyped-def]
    parents, foreign, edges, weights = world
    domain = _domain(parents)
    rows = _rows(parents, edges)
    graded = GradedSet(weights={f"{OWN}c{i}": w for i, w in enumerate(weights)})
    translated = Translator(domain, _mappings(rows)).graded(graded)
    own = set(domain.conditions)
    for f in range(foreign):
        term = f"{PEER}f{f}"
        exact = _reach(rows, own, term, {"exact"})
        narrower = _reach(rows, own, term, {"exact", "up"})
        if exact:
            read = translated.translations[term].understood_as
            assert read in exact
            assert translated.weights[term] == graded.weight(read)
        elif narrower:
            broader = domain.broader
            nearest = {c for c in narrower
                       if not any(c in broader[d] and c != d for d in narrower)}
            assert translated.translations[term].understood_as in nearest
            assert all(translated.weights[term] <= graded.weight(c) for c in nearest)
        else:
            assert term not in translated.weights  # not understood: weighs 0, listed unknown
            assert translated.weight(term) == 0


@SETTINGS
@given(worlds(), st.lists(st.booleans(), min_size=4, max_size=4), st.sampled_from([1, 2]))
def test_a_private_condition_is_never_disclosed_because_of_a_mapping(
        world, private: list[bool], starter: int) -> None:  # type: ignore[no-untyped-def]
    parents, foreign, edges, weights = world
    domain = _domain(parents)
    # The sender speaks the peer vocabulary; some of its conditions are private, and the
    # receiver's mappings name them (as any term of the peer's vocabulary).
    conditions = [StatusCondition(f"{PEER}f{i}", i + 1, disclosable=not private[i])
                  for i in range(4)]
    sender = Party("sender", GradedSet(weights={c.term: 1 for c in conditions}), conditions)
    own_graded = GradedSet(weights={f"{OWN}c{i}": w for i, w in enumerate(weights)})
    plain = Party("receiver", own_graded, [StatusCondition(f"{OWN}c0", 1)])
    mapped = Party("receiver", Translator(domain, _mappings(_rows(parents, edges)))
                   .graded(own_graded), [StatusCondition(f"{OWN}c0", 1)])
    secret = {c.term for c in conditions if not c.disclosable}
    offers = []
    for receiver in (plain, mapped):
        result = negotiate(sender, receiver, starter=starter)
        sent = [t for e in result.transcript if e.sender == "sender" for t in e.disclosed]
        assert secret.isdisjoint(sent)
        offers.append(sent)
    # What the sender disclosed differs at most in how far it got, never in what or in order.
    shorter, longer = sorted(offers, key=len)
    assert longer[: len(shorter)] == shorter


@SETTINGS
@given(st.integers(1, 5), st.lists(st.booleans(), min_size=5, max_size=5),
       st.lists(st.sampled_from(["exact", "equivalent"]), min_size=5, max_size=5),
       st.lists(st.integers(-5, 5), min_size=5, max_size=5))
def test_exact_mappings_are_symmetric_in_effect(n: int, flipped: list[bool],
                                                relations: list[str], weights: list[int]) -> None:
    a, b = _domain([-1] * n, OWN), _domain([-1] * n, PEER)
    rows = []
    for i in range(n):
        pair = (f"{OWN}c{i}", f"{PEER}c{i}")
        s, o = reversed(pair) if flipped[i] else pair
        rows.append((s, RELATION[relations[i]], o))
    mappings = _mappings(rows)
    graded_a = GradedSet(weights={f"{OWN}c{i}": weights[i] for i in range(n)})
    graded_b = GradedSet(weights={f"{PEER}c{i}": -weights[i] for i in range(n)})
    read_a = Translator(a, mappings).graded(graded_a)
    read_b = Translator(b, mappings).graded(graded_b)
    for i in range(n):
        assert read_a.translations[f"{PEER}c{i}"].understood_as == f"{OWN}c{i}"
        assert read_b.translations[f"{OWN}c{i}"].understood_as == f"{PEER}c{i}"
        assert read_a.weights[f"{PEER}c{i}"] == weights[i]
        assert read_b.weights[f"{OWN}c{i}"] == -weights[i]
