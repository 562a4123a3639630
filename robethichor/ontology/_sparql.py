"""The SPARQL queries and rules of ``.rq`` files, evaluated by oxigraph over rdflib graphs.

rdflib's evaluator is written in Python, and its parser (pyparsing) took
10-60 ms per text: parsing the texts alone was two fifths of ``explain``'s
CPU, paid by every command at start. Oxigraph (``pyoxigraph``, in Rust)
parses a text in microseconds and evaluates it natively, so a text is read
from its file once and handed to oxigraph on every call, never parsed in
Python.

The documents stay rdflib graphs (what the loaders, SHACL and the messages
use). Each graph a query reads is copied into one process-wide oxigraph
store once, as a named graph of its own, and a query runs over the named
graphs of the graphs it is given (their union, as ``ReadOnlyGraphAggregate``
gave it). A graph is copied again when it changed (the rules' working graph
grows between rounds), and dropped from the store when the graph is
collected. A converted document (the paper's JSON, on a ``PendingStore``) is
copied from its N-Triples text, parsed in Rust, not term by term. A graph on a
``CountedStore`` tells a change by its store's version, stamped by every
write; any other by its size,
so such a graph must not be edited in place after a query read it except by
adding triples, which the loaded documents, the domain and the working graphs
all respect. Inputs reach a query only as bound values
(``bindings``, oxigraph's substitutions): no IRI or user string is ever
pasted into query text.

Rows come back as rdflib terms in tuples named by the query's variables
(``row.cp``, ``row[0]``), CONSTRUCT results as rdflib triples: the callers
cannot tell the engines apart, and ``tests/ontology/test_native_queries.py`` holds
every query and rule to rdflib's rows.
"""

from __future__ import annotations

import re as _re
import threading
import weakref
from collections import namedtuple
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from functools import cache, lru_cache
from itertools import count
from pathlib import Path
from typing import Any, NamedTuple, Protocol, cast

import pyoxigraph as ox
from rdflib import BNode, Graph, Literal, URIRef
from rdflib.graph import ReadOnlyGraphAggregate
from rdflib.namespace import NamespaceManager
from rdflib.paths import Path as RdfPath
from rdflib.term import Node

from robethichor._resources import query_path

from ._engines import PendingStore, pending_triples, version_of
from ._namespaces import OWL, PAPER, RDF, RDFS, RE, SKOS, XSD

__all__ = [
    "INIT_NS",
    "check",
    "construct",
    "OPAQUE",
    "VARIABLE",
    "construct_parts",
    "blank_spans",
    "pending_text",
    "native",
    "native_triples",
    "native_quads_of",
    "PathPattern",
    "Quad",
    "Row",
    "Triple",
    "TriplePattern",
    "Written",
    "query_text",
    "rdflib_triples",
    "scratch",
    "select",
    "union",
]

#: An rdflib triple as the queries give and take them.
Triple = tuple[Node, Node, Node]
#: A triple pattern (``None`` a wildcard), as rdflib's ``remove`` takes it.
TriplePattern = tuple[Node | None, Node | None, Node | None]
#: A triple pattern whose predicate may be a property path, as rdflib's ``triples`` takes it.
PathPattern = tuple[Node | None, Node | RdfPath | None, Node | None]
#: A triple with the graph it is in (rdflib's ``addN``).
Quad = tuple[Node, Node, Node, Graph]


class Row(Protocol):
    """A row of ``select``: rdflib terms named by the query's variables (``row.cp``, ``row[0]``).

    The columns are the query text's, unknown to the type checker, and a
    column is an IRI, a literal, a blank node or ``None`` (unbound) as the
    query says: the callers, who know their query, say which.
    """

    def __getattr__(self, name: str) -> Any: ...  # Any: a column named by the .rq text
    def __getitem__(self, index: int) -> Any: ...  # Any: a column named by the .rq text
    def __iter__(self) -> Iterator[Any]: ...  # Any: the columns, as the .rq text binds them
    def __len__(self) -> int: ...

INIT_NS = {
    "re": RE,
    "paper": PAPER,
    "rdf": RDF,
    "rdfs": RDFS,
    "owl": OWL,
    "xsd": XSD,
    "skos": SKOS,
}
_PREFIXES = {prefix: str(namespace) for prefix, namespace in INIT_NS.items()}

# -- terms, both ways ---------------------------------------------------------------

_NAMED, _BLANK, _LITERAL = ox.NamedNode, ox.BlankNode, ox.Literal
_IRIS: dict[str, ox.NamedNode] = {}
_BACK: dict[str, URIRef] = {}
_LITERALS: dict[Literal, ox.Literal] = {}
_MAX_TERMS = 65536
_STRING = str(XSD.string)
#: rdflib blank node ids that oxigraph refuses as ids (rare), both ways.
_ODD_BLANKS: dict[str, ox.BlankNode] = {}
_ODD_BACK: dict[str, BNode] = {}


def _blank(term: BNode) -> ox.BlankNode:
    try:
        return _BLANK(term)
    except ValueError:
        found = _ODD_BLANKS.get(term)
        if found is None:
            found = _ODD_BLANKS[term] = _BLANK()
            _ODD_BACK[found.value] = term
        return found


def native(term: Node) -> Any:  # Any: an ox.NamedNode, BlankNode or Literal, as ``term`` is
    """The oxigraph term for an rdflib IRI, blank node or literal (IRIs kept, a domain's recur)."""
    kind = type(term)
    if kind is URIRef:
        iri = cast(URIRef, term)
        found = _IRIS.get(iri)
        if found is None:
            if len(_IRIS) >= _MAX_TERMS:
                _IRIS.clear()
            found = _IRIS[iri] = _NAMED(iri)
        return found
    if kind is BNode:
        return _blank(cast(BNode, term))
    if isinstance(term, Literal):
        # (rdflib compares literals by lexical form, datatype and language: a key as good
        # as the literal itself, and a profile's grades repeat a handful of values)
        literal = _LITERALS.get(term)
        if literal is None:
            if len(_LITERALS) >= _MAX_TERMS:
                _LITERALS.clear()
            lang = term.language
            datatype = term.datatype
            literal = _LITERALS[term] = (
                _LITERAL(term, language=lang) if lang else
                _LITERAL(term, datatype=native(datatype) if datatype is not None else None))
        return literal
    if isinstance(term, URIRef):
        return _NAMED(term)
    if isinstance(term, BNode):
        return _blank(term)
    raise TypeError(f"no oxigraph form for {term!r}")


def native_triples(triples: Iterable[Triple]) -> list[tuple[Any, Any, Any]]:  # Any: native()
    """Oxigraph ``(s, p, o)`` tuples for rdflib triples (each term converted once per call:
    a document names a few hundred terms in thousands of triples)."""
    seen: dict[Node, Any] = {}  # Any: native()'s
    get, conv = seen.get, native
    out = []
    for s, p, o in triples:
        a = get(s)
        if a is None:
            a = seen[s] = conv(s)
        b = get(p)
        if b is None:
            b = seen[p] = conv(p)
        c = get(o)
        if c is None:
            c = seen[o] = conv(o)
        out.append((a, b, c))
    return out


_NTRIPLES = ox.RdfFormat.N_TRIPLES


def _written(term: Node) -> str:
    """``term`` in N-Triples, checked by oxigraph as ``native`` checks it (so the text loads
    ``lenient``, two fifths faster); "" for a blank node or an IRI oxigraph refuses."""
    if type(term) is URIRef:
        try:
            return str(_NAMED(term))  # (not kept: a document's own IRIs never recur)
        except ValueError:
            return ""
    return "" if isinstance(term, BNode) else str(native(term))


class Written(NamedTuple):
    """A converted document in N-Triples: its text, and its distinct subjects as written."""

    text: str
    subjects: tuple[str, ...]


def pending_text(graph: Graph) -> Written | None:
    """A converted document's triples as N-Triples (``PendingStore``), written once; else
    None, also when a term has no plain form (then the graph is converted term by term)."""
    triples = pending_triples(graph)
    if triples is None:
        return None
    derived = cast(PendingStore, graph.store).derived
    found = derived.get("ntriples")
    if found is None:
        found = derived["ntriples"] = _write(triples) or False
    return cast(Written, found) or None


def _write(triples: Sequence[Triple]) -> Written | None:
    seen: dict[int, str] = {}  # by id: the list holds every term, so no id is reused meanwhile
    get, lines, subjects = seen.get, [], []
    for s, p, o in triples:
        a = get(id(s))
        if a is None:
            a = seen[id(s)] = _written(s)
        b = get(id(p))
        if b is None:
            b = seen[id(p)] = _written(p)
        c = get(id(o))
        if c is None:
            c = seen[id(o)] = _written(o)
        lines.append(f"{a} {b} {c} .\n")
        subjects.append(a)
    if "" in seen.values():
        return None
    return Written("".join(lines), tuple(dict.fromkeys(subjects)))


def rdflib_triples(triples: Iterable[ox.Triple | ox.Quad]) -> list[Triple]:
    """rdflib ``(s, p, o)`` tuples for oxigraph triples or quads (their graph left out)."""
    conv = _rdflib
    return [(conv(t.subject), conv(t.predicate), conv(t.object)) for t in triples]


def _rdflib(term: Any) -> Any:  # Any: an oxigraph term in, its rdflib term (or None) out
    """The rdflib term for an oxigraph term (``None`` stays ``None``: an unbound variable)."""
    kind = type(term)
    if kind is _NAMED:
        value = term.value
        found = _BACK.get(value)
        if found is None:
            if len(_BACK) >= _MAX_TERMS:
                _BACK.clear()
            found = _BACK[value] = URIRef(value)
        return found
    if kind is _LITERAL:
        if term.language:
            return Literal(term.value, lang=term.language)
        datatype = term.datatype.value
        # rdflib reads a plain literal as one without a datatype
        return Literal(term.value, datatype=None if datatype == _STRING else URIRef(datatype))
    if kind is _BLANK:
        value = term.value
        return _ODD_BACK.get(value) or BNode(value)
    if term is None:
        return None
    raise TypeError(f"no rdflib form for {term!r}")


# -- the store of the graphs queries read ---------------------------------------------

#: What tells a later query whether a copied graph changed: ``(1, version)`` for a graph
#: on a ``CountedStore``, ``(0, size)`` for any other (or for a list handed to ``adopt``,
#: until its size was checked once).
_Stamp = tuple[int, int]
_Entry = tuple["weakref.ref[Graph]", ox.NamedNode, _Stamp]


def _current(found: _Entry, graph: Graph) -> _Stamp | None:
    """The stamp of ``found`` if it holds this very ``graph`` unchanged since copied, else None.

    A graph on a ``CountedStore`` answers by its version, any other by its size
    (a memory store counts by walking). A copy made from a list (``adopt``) is
    checked by size once: the answer is then the version, for the caller to keep.
    """
    if found[0]() is not graph:
        return None
    kind, value = found[2]
    version = version_of(graph)  # read before the size: a write in between changes it
    if kind:
        return found[2] if version == value else None
    if value != len(graph):
        return None
    return found[2] if version is None else (1, version)


class _Graphs:
    """One oxigraph store holding each graph a query read as a named graph (module docstring)."""

    def __init__(self) -> None:
        self.store = ox.Store()
        self.lock = threading.Lock()
        self.kept: dict[int, _Entry] = {}
        self.names = count()

    def name_of(self, graph: Graph) -> ox.NamedNode:
        key = id(graph)
        found = self.kept.get(key)
        # (a size stamp is checked under the lock only, where it is replaced: one walk)
        if found is not None and found[2][0] and _current(found, graph) is found[2]:
            return found[1]
        with self.lock:
            found = self.kept.get(key)
            stamp = None if found is None else _current(found, graph)
            if found is not None and stamp is not None:
                if stamp is not found[2]:  # checked by size once: by version from now on
                    self.kept[key] = (found[0], found[1], stamp)
                return found[1]
            name = _NAMED(f"urn:robethichor:graph:{next(self.names)}")
            version = version_of(graph)  # read before the triples: a later write changes it
            if version is None or not self._loaded(graph, name):
                triples = native_triples(graph)  # (else the size, from the triples just read)
                self.store.extend([ox.Quad(s, p, o, name) for s, p, o in triples])
            stamp = (0, len(triples)) if version is None else (1, version)
            if found is not None:
                self._drop(key, found[1])
            finalizer = weakref.finalize(graph, self._drop, key, name)
            finalizer.atexit = False
            self.kept[key] = (weakref.ref(graph), name, stamp)
            return name

    def _loaded(self, graph: Graph, name: ox.NamedNode) -> bool:
        """Whether a converted document's N-Triples text (``pending_text``) filled ``name``."""
        text = pending_text(graph)
        if text is None:
            return False
        try:
            self.store.load(text.text, format=_NTRIPLES, to_graph=name, lenient=True)
        except SyntaxError:  # (all or nothing: never, the terms were checked when written)
            return False
        return True

    def _drop(self, key: int, name: ox.NamedNode) -> None:
        found = self.kept.get(key)
        if found is not None and found[1] == name:
            del self.kept[key]
        self.store.remove_graph(name)


_GRAPHS = _Graphs()


def native_quads_of(graph: Graph) -> list[ox.Quad]:
    """Oxigraph quads (default graph) of ``graph``, read back from the store queries use.

    The graph is converted once for both (a domain is queried and is the
    background of validation): reading its named graph back costs no
    Python term conversion.
    """
    name = _GRAPHS.name_of(graph)
    quad = ox.Quad
    return [quad(q.subject, q.predicate, q.object)
            for q in _GRAPHS.store.quads_for_pattern(None, None, None, name)]


def _names(graphs: Graph | Sequence[Graph]) -> list[ox.NamedNode | ox.BlankNode | ox.DefaultGraph]:
    parts: list[Graph] = []
    # (a list of the union type: Store.query's default_graph is invariant in its items)
    for graph in [graphs] if isinstance(graphs, Graph) else graphs:
        if isinstance(graph, ReadOnlyGraphAggregate):
            parts.extend(graph.graphs)
        else:
            parts.append(graph)
    return [_GRAPHS.name_of(g) for g in parts]


# -- queries -----------------------------------------------------------------------------


@cache
def _text(path: Path) -> str:
    return path.read_text(encoding="utf-8")


def query_text(query: str | Path) -> str:
    """The text of a package query (``queries/<name>.rq``) or of a ``.rq`` file, read once."""
    return _text(query if isinstance(query, Path) else query_path(query))


_Result = ox.QuerySolutions | ox.QueryBoolean | ox.QueryTriples


def _run(query: str | Path, graphs: Graph | Sequence[Graph],
         bindings: Mapping[str, Node] | None) -> _Result:
    substitutions = {ox.Variable(k): native(v) for k, v in (bindings or {}).items()}
    return _GRAPHS.store.query(query_text(query), prefixes=_PREFIXES,
                               default_graph=_names(graphs), substitutions=substitutions)


@cache
def _row_type(names: tuple[str, ...]) -> Callable[..., Row]:
    return cast("Callable[..., Row]", namedtuple("Row", names, rename=True))


def select(query: str | Path, graphs: Graph | Sequence[Graph],
           bindings: Mapping[str, Node] | None = None) -> list[Row]:
    """The rows of a SELECT ``query`` over the union of ``graphs``, as rdflib terms.

    ``query`` names a package query or is the path of a ``.rq`` file. Each
    row is a tuple named by the query's variables (unbound: ``None``). A
    variable of ``bindings`` must be projected (oxigraph substitutes only
    those) and is left out of the rows: its value is the caller's own.
    """
    solutions = _run(query, graphs, bindings)
    if not isinstance(solutions, ox.QuerySolutions):
        raise TypeError(f"{query} is no SELECT query")
    names = tuple(v.value for v in solutions.variables)
    keep = [i for i, name in enumerate(names) if not bindings or name not in bindings]
    row = _row_type(tuple(names[i] for i in keep))
    back = _rdflib
    if len(keep) == len(names):
        return [row(*(back(term) for term in solution)) for solution in solutions]
    return [row(*(back(solution[i]) for i in keep)) for solution in solutions]


def construct(query: str | Path, graphs: Graph | Sequence[Graph],
              bindings: Mapping[str, Node] | None = None) -> list[Triple]:
    """The triples of a CONSTRUCT ``query`` over the union of ``graphs``, as rdflib terms.

    A rule may compare against a bound option in a FILTER only (``?margin``)
    or not mention a bound variable at all (``?ctx`` in a rule about the
    user), and oxigraph substitutes only variables its pattern binds: the
    bindings the text mentions are given as one ``VALUES`` row opening the
    WHERE group instead (``_opening_values``), the only text composed here.
    """
    if not bindings:
        result = _run(query, graphs, None)
    else:
        text = _opening_values(query_text(query), bindings)
        result = _GRAPHS.store.query(text, prefixes=_PREFIXES, default_graph=_names(graphs))
    if not isinstance(result, ox.QueryTriples):
        raise TypeError(f"{query} is no CONSTRUCT query")
    back = _rdflib
    return [(back(t.subject), back(t.predicate), back(t.object)) for t in result]


@lru_cache(maxsize=256)
def _values_at(text: str) -> tuple[int, frozenset[str]]:
    """Where the WHERE group of a CONSTRUCT ``text`` opens, and the variables ``text`` names."""
    prologue, template, where = construct_parts(text)
    start = len(text) - len(where)
    return (start + blank_spans(where).index("{") + 1,
            frozenset(m.group(1) for m in VARIABLE.finditer(blank_spans(text))))


def _opening_values(text: str, bindings: Mapping[str, Node]) -> str:
    """``text`` with the ``bindings`` it names as a VALUES row opening its WHERE group.

    The row is written by oxigraph's own serialiser from terms it checked
    (an IRI with a space or a ``>`` is no ``NamedNode``; a literal's quotes
    are escaped), so no input can change what the query says. Like rdflib's
    ``initBindings``, the values are in force in the whole group, its
    FILTERs included.
    """
    at, named = _values_at(text)
    used = [(name, value) for name, value in bindings.items() if name in named]
    if not used:
        return text
    variables = " ".join(f"?{name}" for name, _ in used)
    row = " ".join(str(native(value)) for _, value in used)
    return f"{text[:at]} VALUES ({variables}) {{ ({row}) }} {text[at:]}"


def check(text: str) -> str:
    """The form of ``text`` (``"SELECT"``, ``"CONSTRUCT"``, ...); raises ``SyntaxError``."""
    result = ox.Store().query(text, prefixes=_PREFIXES)
    if isinstance(result, ox.QueryTriples):
        return "CONSTRUCT"
    if isinstance(result, ox.QueryBoolean):
        return "ASK"
    return "SELECT"


# -- what a rule's text says, without a parser in Python -------------------------------

#: IRIs, strings and comments: the spans whose braces, ``?`` and ``:`` are no syntax.
OPAQUE = _re.compile(r'<[^<>"{}|^`\\\s]*>|"""(?:.|\n)*?"""|\'\'\'(?:.|\n)*?\'\'\''
                      r'|"(?:[^"\\\n]|\\.)*"|\'(?:[^\'\\\n]|\\.)*\'|#[^\n]*')
VARIABLE = _re.compile(r"[?$]([A-Za-z_][\w]*)")


def blank_spans(text: str) -> str:
    """``text`` with IRIs, strings and comments blanked to spaces, each span kept in place."""
    return OPAQUE.sub(lambda m: " " * len(m.group()), text)


def _braces(masked: str, start: int) -> tuple[int, int]:
    """The first ``{ ... }`` block at or after ``start``: the offsets of its two braces."""
    opened = masked.index("{", start)
    depth = 0
    for at in range(opened, len(masked)):
        if masked[at] == "{":
            depth += 1
        elif masked[at] == "}":
            depth -= 1
            if depth == 0:
                return opened, at
    raise SyntaxError("unbalanced braces")


def construct_parts(text: str) -> tuple[str, str, str]:
    """The prologue (PREFIX lines), the template and the WHERE part of a CONSTRUCT ``text``."""
    masked = blank_spans(text)
    keyword = _re.search(r"\bCONSTRUCT\b", masked, _re.IGNORECASE)
    if keyword is None:
        raise SyntaxError("not a CONSTRUCT query")
    opened, closed = _braces(masked, keyword.end())
    if masked[keyword.end():opened].strip():
        raise SyntaxError("a CONSTRUCT WHERE query has no template of its own")
    return text[:keyword.start()], text[opened + 1:closed], text[closed + 1:]


def scratch() -> Graph:
    """A working graph for derived triples.

    rdflib binds some thirty prefixes on a new graph the first time anything
    asks for its namespaces, which costs about 2 ms: more than the queries on
    the hot path. Working graphs bind none.
    """
    return Graph(bind_namespaces="none")


_QUIET = NamespaceManager(Graph(bind_namespaces="none"), bind_namespaces="none")


def union(graphs: list[Graph]) -> ReadOnlyGraphAggregate:
    """A read-only view over ``graphs`` without copying them (and without prefix set-up).

    A query given the view reads its parts (``select``, ``construct``).
    """
    view = ReadOnlyGraphAggregate(graphs)
    view.namespace_manager = _QUIET
    return view
