"""The closed world: every term of a declared namespace that a file uses must be declared.

SHACL checks the shape of what a document says, but an RDF term nobody
declared is simply another IRI: ``museum:sensory_sensitve`` (one letter
short) in a status would weigh 0, ``museum:d_artwrk`` in a profile would
grade nothing, and either silently changes who wins a negotiation. So a
term a file uses (as a predicate, or as an object: a class, a condition, a
disposition, ...) is refused, a violation, when no loaded graph declares it
and its namespace is closed:

* a namespace the loaded ontologies declare classes or individuals in: the
  project's ``re:``, ``paper:``, ``air:``, ``hos:`` and the author's own
  (``museum:``); every term there is declared by an ontology, so an
  undeclared one can only be a typo;
* a namespace a loaded file binds a prefix to, in which no loaded graph
  declares anything: a prefix bound to a misspelt namespace IRI, or the
  author's terms used without their ontology (``--domain`` forgotten).

Published vocabularies rdflib knows (``rdf:``, ``owl:``, ``xsd:``, ``skos:``,
``sh:``, ``dcterms:``, ...) are not loaded, so they stay open. The one
leniency is the namespace where the paper's JSON mints the names it does
not know (``legacy:``): its terms are left to the shapes, which warn about
them as RobEthiChor-ROS tolerates them; the warning gets the hint. A term
written as a full IRI in a namespace no file binds is left to the shapes
too (open), but where a shape refuses it the refusal gets the hint.

What counts as declared is read from the graphs, never from a list kept
here: every IRI that is the subject of a triple of the domain graph or of a
document validated with it. What kind of term a position expects is read
from the ontologies too: ``rdfs:range`` (``re:gradedDisposition`` ranges
over ``re:Disposition``), the declared properties for a predicate, the
declared classes for ``rdf:type``. "Did you mean ..." is the closest term of
that kind, by edit distance over local names and labels (``rdfs:label``,
``skos:prefLabel``) of the domain and the documents loaded with it.

The shapes stay the validation: ``closed_world`` folds the hint into the
shapes' own violation about the term (``grade ... names museum:d_artwrk,
which is not a disposition ...; did you mean museum:d_artwork?``) and adds a
result of its own only where no shape spoke, so each typo is reported once.
"""

from __future__ import annotations

import re as _re
from collections import ChainMap
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, replace
from difflib import SequenceMatcher
from functools import lru_cache

from rdflib import Graph, URIRef
from rdflib.term import Node

from ._engines import pending_triples
from ._namespaces import LEGACY, OWL, PREFIXES, RDF, RDFS, SKOS, english_text, namespace_of
from ._report import Violation, compact

__all__ = ["CONSTRAINT", "closed_world"]

#: The ``Violation.constraint`` of this check's own results.
CONSTRAINT = "ClosedVocabularyConstraint"

_CLASS_POSITIONS = (RDF.type, RDFS.subClassOf)
_PROPERTY_TYPES = (RDF.Property, OWL.ObjectProperty, OWL.DatatypeProperty,
                   OWL.AnnotationProperty)
_LABELS = (RDFS.label, SKOS.prefLabel)
#: Suggestions are computed for this many distinct unknown terms of one run;
#: a file of thousands of unknown terms is reported without them, quickly.
_SUGGESTED = 32
_CUTOFF = 0.75


@lru_cache(maxsize=1)
def _published() -> frozenset[str]:
    """Namespaces rdflib binds by default (W3C and other published vocabularies) and ours."""
    graph = Graph(bind_namespaces="rdflib")
    return frozenset({str(ns) for _, ns in graph.namespaces()}
                     | {str(ns) for _, ns in PREFIXES})


class _Vocabulary:
    """The declared terms of one graph, by kind, with their labels."""

    def __init__(self, graph: Graph) -> None:
        self.graph = graph
        subjects = {s for s in graph.subjects() if isinstance(s, URIRef)}
        self.declared = frozenset(str(s) for s in subjects)
        properties = {s for t in _PROPERTY_TYPES for s in graph.subjects(RDF.type, t)}
        properties |= set(graph.subjects(RDFS.subPropertyOf))
        classes = set(graph.subjects(RDF.type, OWL.Class)) | set(graph.subjects(RDFS.subClassOf))
        # A namespace is the ontologies' own where they declare a class or an
        # individual in it; declaring a property of another vocabulary (core
        # declares skos:definition) does not make that vocabulary theirs.
        typed = set(graph.subjects(RDF.type)) - set(graph.subjects(RDF.type, OWL.Ontology))
        self.namespaces = frozenset(
            namespace_of(str(s)) for s in (typed | classes) - properties if isinstance(s, URIRef)
        ) - {str(LEGACY)}
        self.properties = frozenset(str(s) for s in properties if isinstance(s, URIRef))
        self.classes = frozenset(str(s) for s in classes if isinstance(s, URIRef))
        self.labels: dict[str, list[str]] = {}
        for predicate in _LABELS:
            for s, label in graph.subject_objects(predicate):
                if isinstance(s, URIRef):
                    self.labels.setdefault(str(s), []).append(str(label))
        self._ranges: dict[str, tuple[str, frozenset[str]] | None] = {}
        # The domain's side of every document run, made once (issue 20: a domain is
        # kept, never walked again per document).
        self.described = frozenset(namespace_of(t) for t in self.declared)
        self.suggestible = [t for t in self.declared if namespace_of(t) in self.namespaces]

    def expected(self, predicate: Node) -> tuple[str, frozenset[str]] | None:
        """What the objects of ``predicate`` are, by its ``rdfs:range``: (label, instances)."""
        key = str(predicate)
        if key not in self._ranges:
            found = None
            for range_ in self.graph.objects(predicate, RDFS.range):
                if not isinstance(range_, URIRef) or range_ not in self.graph.subjects():
                    continue  # a datatype, or a class no loaded ontology declares
                kinds = {range_, *self.graph.transitive_subjects(RDFS.subClassOf, range_)}
                members = {str(s) for k in kinds for s in self.graph.subjects(RDF.type, k)
                           if isinstance(s, URIRef)}
                if members:
                    label = english_text(self.graph.objects(range_, RDFS.label))
                    found = (label if label is not None else compact(str(range_)),
                             frozenset(members))
                    break
            self._ranges[key] = found
        return self._ranges[key]


@lru_cache(maxsize=16)
def _vocabulary(graph: Graph) -> _Vocabulary:
    return _Vocabulary(graph)


def _words(text: str) -> str:
    """``sensorySensitive``, ``sensory_sensitive`` -> ``sensory sensitive``."""
    text = _re.sub(r"([a-z0-9])([A-Z])", r"\1 \2", text)
    return " ".join(_re.split(r"[\W_]+", text)).strip().lower()


def _local(iri: str) -> str:
    return iri[len(namespace_of(iri)):]


def _score(words: str, namespace: str, candidate: str, labels: Sequence[str]) -> float:
    """How close an unknown term (its local name's ``words``) is to ``candidate``."""
    score = 0.0
    tokens = set(words.split())
    for text in (_local(candidate), *labels):
        other = _words(text)
        if other == words:
            score = 1.0
            break
        matcher = SequenceMatcher(None, words, other)
        if matcher.real_quick_ratio() >= _CUTOFF and matcher.quick_ratio() >= _CUTOFF:
            score = max(score, matcher.ratio())
        if text is not candidate and tokens and tokens <= set(other.split()):
            score = max(score, 0.8)  # every word of the typo is in the label
    if namespace_of(candidate) == namespace:
        score += 0.05  # same namespace: the likelier of two equally close terms
    return score


def _closest(term: str, pools: Iterable[Iterable[str]],
             labels: Mapping[str, list[str]]) -> str | None:
    """The declared term closest to ``term``, from the first pool that has a close one."""
    words, namespace = _words(_local(term)), namespace_of(term)
    for pool in pools:
        scored = [(_score(words, namespace, c, labels.get(c, ())), c) for c in pool if c != term]
        scored = [(s, c) for s, c in scored if s >= _CUTOFF]
        if scored:
            return max(scored, key=lambda sc: (sc[0], -len(sc[1]), sc[1]))[1]
    return None


@dataclass(frozen=True)
class _Typo:
    #: The refusal, or None for a name minted for the paper's JSON (a hint only).
    violation: Violation | None
    term: str
    #: What a shape's result about the term gets appended: the namespace note and
    #: "did you mean", or "" when there is neither. A lenient term's is made only
    #: when a shape's result names the term: the bundled domain has a dozen such
    #: names, and guessing each costs a pass over the vocabulary (issue 20).
    make_note: Callable[[], str]

    @property
    def note(self) -> str:
        return self.make_note()


def _refusable(lists: Iterable[list[tuple[Node, Node, Node]]], known: frozenset[str],
               closed: frozenset[str]) -> bool:
    """Whether triples use a term the loop of ``_undeclared`` would report (it reads a
    predicate, and an object that is an IRI): an undeclared one not left open."""
    terms: set[Node] = set()
    for triples in lists:
        terms.update(p for _, p, _ in triples)
        terms.update(o for _, _, o in triples if isinstance(o, URIRef))
    for term in terms:
        if not isinstance(term, URIRef) or str(term) in known:
            continue
        namespace = namespace_of(str(term))
        if namespace in closed or namespace == str(LEGACY) or namespace not in _published():
            return True
    return False


def _undeclared(graphs: Sequence[Graph], domain_graph: Graph) -> list[_Typo]:
    """Each undeclared term of a closed namespace that ``graphs`` use, once per subject.

    Converted documents (``_engines.PendingStore``) are read from their lists:
    when none uses a term that could be reported, rdflib's indexes stay unfilled.
    """
    vocabulary = _vocabulary(domain_graph)
    lists = [None if g is domain_graph else pending_triples(g) for g in graphs]
    own: set[str] = set()
    bound: set[str] = set()
    for graph, triples in zip(graphs, lists, strict=True):
        bound.update(str(ns) for _, ns in graph.namespaces())
        if graph is domain_graph:
            continue
        subjects = graph.subjects() if triples is None else {s for s, _, _ in triples}
        own.update(str(s) for s in subjects if isinstance(s, URIRef))
    known = vocabulary.declared | own
    mine = own - vocabulary.declared
    described = vocabulary.described | {namespace_of(t) for t in mine}
    # A prefix of a loaded file whose namespace nothing loaded declares a term in.
    stray = bound - described - _published() - {str(LEGACY)}
    closed = vocabulary.namespaces | stray
    pending = [t for t in lists if t is not None]
    if len(pending) == len(graphs) and not _refusable(pending, known, closed):
        return []
    own_labels: dict[str, list[str]] = {}
    for graph in graphs:
        if graph is not domain_graph:
            for predicate in _LABELS:
                for s, label in graph.subject_objects(predicate):
                    own_labels.setdefault(str(s), []).append(str(label))
    labels = ChainMap(vocabulary.labels, own_labels)  # the domain's label wins, as before
    # Suggestions name declared terms, never a document's own nodes (a grade).
    suggestible = vocabulary.suggestible + [t for t in mine
                                            if namespace_of(t) in vocabulary.namespaces]
    found: dict[tuple[str, str], _Typo] = {}
    guesses: dict[tuple[str, str], str | None] = {}
    for graph in graphs:
        for s, p, o in graph:
            uses: list[tuple[object, str, frozenset[str]]] = [(p, "property",
                                                               vocabulary.properties)]
            if p in _CLASS_POSITIONS:
                uses.append((o, "class", vocabulary.classes))
            elif isinstance(o, URIRef):
                kind, pool = vocabulary.expected(p) or ("term", frozenset())
                uses.append((o, kind, pool))
            for term, kind, pool in uses:
                if not isinstance(term, URIRef) or str(term) in known:
                    continue
                iri = str(term)
                namespace = namespace_of(iri)
                # Outside the closed world (a full IRI of a namespace no file binds),
                # a term is left to the shapes; where they refuse it, the refusal
                # still gets the hint (<https://elsewhere.org/x#school_group> ->
                # museum:school_group).
                lenient = namespace == str(LEGACY) or (
                    namespace not in closed and namespace not in _published())
                if (namespace not in closed and not lenient) or (str(s), iri) in found:
                    continue
                where = "" if namespace not in stray else (
                    f"no loaded ontology declares a term in {namespace}: is the prefix's "
                    "namespace IRI right, and its ontology loaded (--domain)?")

                def hint(iri: str = iri, kind: str = kind, pool: Iterable[str] = pool) -> str:
                    if (iri, kind) not in guesses:
                        guesses[(iri, kind)] = (_closest(iri, (pool, suggestible), labels)
                                                if len(guesses) < _SUGGESTED else None)
                    guess = guesses[(iri, kind)]
                    return f"did you mean {guess}?" if guess else ""

                def note(where: str = where, hint: Callable[[], str] = hint) -> str:
                    return compact("; ".join(x for x in (where, hint()) if x))

                refusal = None if lenient else _violation(s, p, iri, kind, where, hint())
                found[(str(s), iri)] = _Typo(refusal, iri, note)
    return list(found.values())


def _violation(subject: object, predicate: object, term: str, kind: str, where: str,
               hint: str) -> Violation:
    article = "an" if kind[0] in "aeiou" else "a"
    where = f"; {where}" if where else ""
    hint = f": {hint}" if hint else ""
    message = (f"{term} is not {article} {kind} declared by the loaded ontologies "
               f"(used by {subject}{where}){hint}")
    return Violation(focus=str(subject), path=str(predicate), value=term, constraint=CONSTRAINT,
                     message=compact(message), shape=None, severity="Violation")


def closed_world(results: Iterable[Violation], graphs: Sequence[Graph],
                 domain_graph: Graph) -> list[Violation]:
    """The shapes' ``results`` for ``graphs``, with the closed world's refusals folded in.

    A shape violation about an undeclared term (its focus or its value)
    gets the "did you mean" of that term and stands for it; a shape warning
    about one is dropped (the refusal says more). An undeclared term no
    shape refused gets a result of its own (``CONSTRAINT``). ``graphs`` may
    be ``[domain_graph]``: the domain's own files are held to the same rule.
    """
    typos = _undeclared(list(graphs), domain_graph)
    if not typos:
        return list(results)
    by_term: dict[str, _Typo] = {}
    for typo in typos:
        by_term.setdefault(typo.term, typo)
    covered: set[str] = set()
    out: list[Violation] = []
    for v in results:
        term = v.value if v.value in by_term else v.focus if v.focus in by_term else None
        if term is None:
            out.append(v)
        elif v.severity == "Violation" or by_term[term].violation is None:
            covered.add(term)
            note = by_term[term].note
            out.append(replace(v, message=f"{v.message}; {note}") if note else v)
    out.extend(t.violation for t in typos
               if t.violation is not None and t.term not in covered)
    return out
