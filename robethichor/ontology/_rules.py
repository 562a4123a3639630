"""Inference rules: SPARQL CONSTRUCT files in ``rules/``, run to a fixpoint.

Raw observations (where the robot is, flight and boarding times, the user's
age or temperature) become context classes and status conditions. Each rule
is one ``.rq`` file with a documented header; its options (margins,
thresholds) are bound with ``initBindings`` from a typed ``RuleOptions``. A
rule may produce two kinds of fact:

* ``?ctx a <context class>`` — an inferred context class;
* ``?status re:hasAssertion [ re:condition <condition> ]`` — an inferred
  status condition, which becomes a ``re:ConditionAssertion`` with an IRI
  derived from the status, ``re:holds true``, ``re:inferredBy <rule>`` and a
  disclosure order after every asserted condition.

The user's own assertions win: a condition the status asserts (true or
false), or whose broader condition it asserts false, is never inferred.

Rules belong to domains. Three kinds of rule run:

* the bundled rules (``rules/``), each only when the loaded ontologies know
  every term it concludes (read from the rule's CONSTRUCT template): with only
  a campus domain loaded, the ``elderly`` rule, which concludes
  ``paper:elderly``, stays silent instead of producing a term of a module
  that was never loaded;
* the rules a domain ontology declares with ``re:rules <folder/>`` or
  ``re:rules <file.rq>`` (relative IRIs resolve against the ontology file, so
  a domain and its rules travel together, also into an agent);
* the rules added with ``RuleOptions(extra_rules=...)`` or, on the command
  line, ``--rules DIR`` (which ``domain_with_rules`` turns into a
  ``re:rules`` declaration on the domain, so every consumer of the domain --
  explain, negotiate, an agent's Ethics Manager -- runs them).

A rule its author chose (declared or given) must conclude known terms: a
condition or context class the ontologies do not know is an error naming the
rule and the term, never a silent no-op, since it is almost always a typo.
Rules are read from local files only; a ``re:rules`` value that is not a
``file:`` IRI is refused, never fetched.
"""

from __future__ import annotations

import re as _re
import weakref
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import timedelta
from decimal import Decimal
from functools import lru_cache
from pathlib import Path
from urllib.parse import unquote, urlparse
from urllib.request import url2pathname

import pyoxigraph as ox
from rdflib import Graph, Literal, URIRef
from rdflib.term import Node

from robethichor._errors import InputError, InvalidInputError
from robethichor._limits import regular_file
from robethichor._resources import data_dir

from ._domain import Domain
from ._namespaces import RDF, RDFS, RE, RULES, XSD
from ._sparql import (
    INIT_NS,
    OPAQUE,
    VARIABLE,
    Triple,
    blank_spans,
    check,
    construct,
    construct_parts,
    query_text,
    rdflib_triples,
    scratch,
    union,
)

__all__ = [
    "RULES_NS",
    "Inference",
    "Rule",
    "RuleOptions",
    "RuleRun",
    "declared_rule_paths",
    "domain_with_rules",
    "load_rules",
    "rules_for",
    "run_rules",
]

RULES_NS = str(RULES)  # the rules' namespace (``_namespaces.RULES``), as a string
_MAX_ROUNDS = 20


@dataclass(frozen=True, kw_only=True)
class RuleOptions:
    """The parameters of the bundled rules (bound into the rules as variables).

    ``rules_dir`` replaces the bundled ``rules/`` folder by another one;
    ``extra_rules`` adds rule folders or files to it (a domain's own rules).
    """

    rushing_margin: timedelta = timedelta(minutes=45)
    boarding_margin: timedelta = timedelta(minutes=20)
    elderly_age: int = 65
    fever_celsius: Decimal = Decimal("38.0")
    rules_dir: Path | None = None
    extra_rules: tuple[Path, ...] = ()

    def literal(self, name: str) -> Literal:
        """The option ``name`` as the RDF literal a rule compares against."""
        value = getattr(self, name)
        if isinstance(value, timedelta):
            return Literal(value)  # xsd:dayTimeDuration
        if isinstance(value, Decimal):
            return Literal(value, datatype=XSD.decimal)
        if isinstance(value, int):
            return Literal(value, datatype=XSD.integer)
        raise TypeError(f"rule option {name} has no RDF form")


@dataclass(frozen=True)
class Rule:
    """One rule file: its IRI (``rules:<file stem>``), path, header text and parameters."""

    iri: str
    path: Path
    description: str
    parameters: Mapping[str, str] = field(default_factory=dict)  # variable -> RuleOptions field
    defaults: Mapping[str, Literal] = field(default_factory=dict)  # variable -> literal

    @property
    def name(self) -> str:
        return self.path.stem

    @property
    def text(self) -> str:
        """The rule's SPARQL text, read once (oxigraph parses it on each run, in microseconds)."""
        return query_text(self.path)

    @property
    def concludes(self) -> tuple[tuple[str, str], ...]:
        """The terms the rule's CONSTRUCT template names: ``("condition" | "class", IRI)``.

        A template with a variable in that place (``?ctx a ?contextClass``)
        names nothing, and such a rule always runs.
        """
        return _concludes(self.text)

    @property
    def reads(self) -> frozenset[str]:
        """The IRIs the rule's WHERE clause names (the predicates ``explain`` says it used).

        Read from the text (prefixed names resolved), not from a parse: a
        class or a value the clause names is in it too, which only widens
        what ``explain`` shows beside a fired rule by terms that are no
        predicate of an observed value.
        """
        return _reads(self.text)


# -- what a rule's text says, without a parser in Python (spans: ``_sparql``) --------

_PREFIXES = {prefix: str(namespace) for prefix, namespace in INIT_NS.items()}
_PREFIX_DECL = _re.compile(r"PREFIX\s+([\w.-]*):\s*<([^>]*)>", _re.IGNORECASE)
_PREFIXED = _re.compile(r"(?<![\w?$:])([A-Za-z][\w.-]*)?:((?:[\w-]|\.(?=[\w-]))*)")
_VAR_NS = "urn:robethichor:variable:"


def _template_triples(text: str) -> list[Triple]:
    """The triples a CONSTRUCT ``text``'s template names, a variable as ``urn:...variable:v``.

    Oxigraph reads the template (as ``CONSTRUCT { ... } WHERE {}`` with each
    variable turned into an IRI), so what a rule concludes is known without
    parsing the rule in Python.
    """
    prologue, template, _where = construct_parts(text)
    masked = blank_spans(template)
    pieces, last = [], 0
    for match in VARIABLE.finditer(masked):
        pieces += [template[last:match.start()], f"<{_VAR_NS}{match.group(1)}>"]
        last = match.end()
    pieces.append(template[last:])
    query = f"{prologue}CONSTRUCT {{{''.join(pieces)}}} WHERE {{}}"
    result = ox.Store().query(query, prefixes=_PREFIXES)
    assert isinstance(result, ox.QueryTriples)  # a CONSTRUCT text, composed just above
    return rdflib_triples(result)


def _is_variable(term: Node) -> bool:
    """Whether ``term`` (from ``_template_triples``) stands for a variable of the template."""
    return isinstance(term, URIRef) and term.startswith(_VAR_NS)


def _named_iris(text: str, part: str) -> frozenset[str]:
    """Every IRI ``part`` (a piece of ``text``) names, prefixed names resolved with ``text``'s."""
    prefixes = {**_PREFIXES, **dict(_PREFIX_DECL.findall(_masked_comments(text)))}
    found = {m.group()[1:-1] for m in OPAQUE.finditer(part) if m.group().startswith("<")}
    for match in _PREFIXED.finditer(blank_spans(part)):
        namespace = prefixes.get(match.group(1) or "")
        if namespace is not None:
            found.add(namespace + match.group(2))
    return frozenset(found)


def _masked_comments(text: str) -> str:
    return _re.sub(r"(?m)^\s*#[^\n]*", "", text)


@lru_cache(maxsize=256)
def _concludes(text: str) -> tuple[tuple[str, str], ...]:
    out = []
    for _s, p, o in _template_triples(text):
        if not isinstance(o, URIRef) or _is_variable(o):
            continue
        if p == RE.condition:
            out.append(("condition", str(o)))
        elif p == RDF.type:
            out.append(("class", str(o)))
    return tuple(sorted(set(out)))


@lru_cache(maxsize=256)
def _reads(text: str) -> frozenset[str]:
    return _named_iris(text, construct_parts(text)[2])


@dataclass(frozen=True, slots=True)
class Inference:
    """One inferred fact and the rule that made it (IRIs as strings)."""

    subject: str
    predicate: str
    object: str
    rule: str


@dataclass(frozen=True)
class RuleRun:
    """What the rules inferred: context classes, condition assertions and the triples."""

    context_classes: tuple[str, ...]
    inferences: tuple[Inference, ...]
    graph: Graph


_PARAM = _re.compile(r"^#\s*parameters?:\s*\?(\w+)\s+\S+\s+RuleOptions\.(\w+)")
# A domain rule's own parameter with its value: "# parameters: ?margin xsd:dayTimeDuration = PT15M"
_DEFAULT = _re.compile(r"^#\s*parameters?:\s*\?(\w+)\s+xsd:(\w+)\s*=\s*(\S+)\s*$")


def _header(text: str, path: Path) -> tuple[str, dict[str, str], dict[str, Literal]]:
    lines: list[str] = []
    params: dict[str, str] = {}
    defaults: dict[str, Literal] = {}
    for number, line in enumerate(text.splitlines(), start=1):
        if not line.startswith("#"):
            break
        lines.append(line.lstrip("# ").rstrip())
        match = _PARAM.match(line)
        if match:
            params[match.group(1)] = match.group(2)
            continue
        match = _DEFAULT.match(line)
        if match:
            var, datatype, lexical = match.groups()
            value = Literal(lexical, datatype=XSD[datatype])
            if value.ill_typed:
                raise InputError(f"rule parameter ?{var}: {lexical!r} is not a valid "
                                 f"xsd:{datatype}", source=path, line=number)
            defaults[var] = value
    return "\n".join(lines), params, defaults


def _read_rule(path: Path) -> Rule:
    regular_file(path)  # a FIFO named *.rq would block the read forever
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise InputError(f"cannot read rule: {error}", source=path) from None
    description, params, defaults = _header(text, path)
    for option in params.values():
        if option not in RuleOptions.__dataclass_fields__:
            raise InputError(f"rule parameter names unknown option {option!r}", source=path)
    rule = Rule(RULES_NS + path.stem, path, description, params, defaults)
    try:
        form = check(text)  # oxigraph parses it now, so a bad rule fails at load
    except SyntaxError as error:
        raise InputError(f"malformed rule: {error}", source=path) from None
    if form != "CONSTRUCT":
        raise InputError("a rule must be a SPARQL CONSTRUCT query", source=path)
    try:
        rule.concludes  # noqa: B018 - read the template now, as the rule was checked
    except SyntaxError as error:
        raise InputError(f"malformed rule: {error}", source=path) from None
    return rule


@lru_cache(maxsize=32)
def _load_rules(folder: Path) -> tuple[Rule, ...]:
    if folder.is_file():
        return (_read_rule(folder),)
    return tuple(_read_rule(path) for path in sorted(folder.glob("*.rq")))


def _rule_folder(path: Path, what: str) -> Path:
    if not path.exists():
        raise InputError(f"no such {what}", source=path)
    if not path.is_dir():
        regular_file(path)  # a FIFO or a device is neither a folder nor a rule: never ignored
    if path.is_file() and path.suffix != ".rq":
        raise InputError(f"a rule file must end in .rq ({what})", source=path)
    return path.resolve()


def load_rules(options: RuleOptions | None = None) -> tuple[Rule, ...]:
    """The rules of ``options.rules_dir`` (default: the bundled ``rules/``), prepared once.

    With ``options.extra_rules``, the rules of those folders (or files) follow.
    """
    folder = Path(options.rules_dir if options and options.rules_dir else data_dir("rules"))
    if not folder.is_dir():
        raise InputError("no such rules folder", source=folder)
    rules = _load_rules(folder.resolve())
    extra = options.extra_rules if options else ()
    return _merge(rules, [_load_rules(_rule_folder(Path(p), "rules folder")) for p in extra])


def _merge(first: tuple[Rule, ...], more: Iterable[tuple[Rule, ...]]) -> tuple[Rule, ...]:
    """``first`` then ``more``, each rule once; two different files with one name are an error.

    A rule is named by its file stem (its IRI is ``rules:<stem>``), so two
    rules of one name would be indistinguishable in an explanation.
    """
    by_name = {rule.name: rule for rule in first}
    out = list(first)
    for rules in more:
        for rule in rules:
            known = by_name.get(rule.name)
            if known is not None:
                if known.path != rule.path:
                    raise InputError(
                        f"two rules are named {rule.name!r} ({known.path} and {rule.path}); "
                        "rename one", source=rule.path)
                continue
            by_name[rule.name] = rule
            out.append(rule)
    return tuple(out)


def declared_rule_paths(domain_graph: Graph) -> tuple[Path, ...]:
    """The rule folders and files the ontologies of ``domain_graph`` declare (``re:rules``).

    Only ``file:`` IRIs are accepted: a rule is code the robot runs, so it is
    never fetched from the network.
    """
    out = []
    for value in sorted(set(domain_graph.objects(None, RE.rules)), key=str):
        parsed = urlparse(str(value))
        if not isinstance(value, URIRef) or parsed.scheme != "file":
            raise InputError(
                f"re:rules {value}: expected a local rules folder or .rq file (a relative IRI "
                "in the ontology file); rules are never fetched", term=str(value))
        out.append(_rule_folder(Path(url2pathname(unquote(parsed.path))), "rules folder"))
    return tuple(out)


def domain_with_rules(domain: Domain, folders: Iterable[str | Path]) -> Domain:
    """``domain`` plus a ``re:rules`` declaration for each of ``folders`` (``--rules DIR``).

    The rules then travel with the domain to every situation made from it
    (explain, negotiate, an agent's Ethics Manager). Returns ``domain``
    itself when ``folders`` is empty; otherwise a new ``Domain`` over a copy
    of its graph (the bundled domain is shared and never changed).
    """
    paths = [_rule_folder(Path(p), "rules folder") for p in folders]
    if not paths:
        return domain
    graph = Graph(bind_namespaces="none")
    for prefix, namespace in domain.graph.namespaces():
        graph.bind(prefix, namespace, override=True)
    graph += domain.graph
    node = URIRef("urn:robethichor:command-line")
    for path in paths:
        graph.add((node, RE.rules, URIRef(path.as_uri())))
    checked = Domain(graph, sources=domain.sources, shapes=domain.shape_files)
    # what the domain's loading decided travels with it (JSON notes, free context names)
    checked.notes, checked.free_context_names = domain.notes, domain.free_context_names
    rules_for(checked, None)  # a malformed rule or an unknown conclusion fails now
    return checked


def _known(domain_graph: Graph, kind: str, term: str) -> bool:
    top = RE.StatusCondition if kind == "condition" else RE.Context
    node = URIRef(term)
    return node == top or top in domain_graph.transitive_objects(node, RDFS.subClassOf)


_PLANS: weakref.WeakKeyDictionary[Graph, dict[RuleOptions, tuple[Rule, ...]]] = (
    weakref.WeakKeyDictionary())


def rules_for(domain: Domain | Graph, options: RuleOptions | None) -> tuple[Rule, ...]:
    """The rules that run for ``domain`` (a ``Domain`` or its graph) with ``options``.

    The bundled rules whose conclusions the domain knows, then the rules
    the domain declares and the ``extra_rules`` of ``options``; cached per
    domain graph and options.
    """
    graph = domain.graph if isinstance(domain, Domain) else domain
    key = options or RuleOptions()
    try:
        plans = _PLANS.setdefault(graph, {})
    except TypeError:  # a graph that cannot be weakly referenced: no cache
        plans = {}
    if key in plans:
        return plans[key]
    folder = Path(key.rules_dir if key.rules_dir else data_dir("rules"))
    if not folder.is_dir():
        raise InputError("no such rules folder", source=folder)
    bundled = tuple(
        rule for rule in _load_rules(folder.resolve())
        if all(_known(graph, kind, term) for kind, term in rule.concludes)
    )
    chosen = [
        _load_rules(p)
        for p in (*declared_rule_paths(graph),
                  *(_rule_folder(Path(p), "rules folder") for p in key.extra_rules))
    ]
    for rules in chosen:
        for rule in rules:
            for kind, term in rule.concludes:
                if not _known(graph, kind, term):
                    what = "status condition" if kind == "condition" else "context class"
                    raise InvalidInputError(
                        f"{rule.path}: rule {rule.name} concludes {term}, which is not a "
                        f"{what} of the loaded ontologies")
    plan = _merge(bundled, chosen)
    plans[key] = plan
    return plan


def _local(iri: str) -> str:
    return _re.split(r"[#/]", iri)[-1]


def run_rules(
    data: Sequence[Graph],
    *,
    ctx: str,
    user: str | None,
    status: str,
    asserted: Mapping[str, bool],
    broader: Callable[[str], frozenset[str]],
    next_order: int,
    options: RuleOptions | None = None,
) -> RuleRun:
    """Run the rules over ``data`` (domain, status, context, observations) to a fixpoint.

    ``data[0]`` is the domain: it decides which rules run (``rules_for``).

    ``asserted`` maps each condition the user asserted to its truth value and
    ``broader`` gives a condition with its broader ones (called only when a
    rule infers a condition): together they decide what the user has already
    said, which no rule overrides.
    """
    options = options or RuleOptions()
    rules = rules_for(data[0], options) if data else load_rules(options)
    inferred = scratch()
    view = union([*data, inferred])
    ctx_node, status_node = URIRef(ctx), URIRef(status)
    base: dict[str, Node] = {"ctx": ctx_node, "status": status_node}
    # Without a known user, bind a node that matches nothing rather than
    # letting ?user range over every subject.
    base["user"] = URIRef(user) if user is not None else URIRef("urn:robethichor:no-user")
    denied = {c for c, holds in asserted.items() if not holds}
    classes: list[str] = []
    inferences: list[Inference] = []
    known_conditions: set[str] = set(asserted)
    order = next_order
    for _ in range(_MAX_ROUNDS):
        added = False
        for rule in rules:
            bindings = dict(base)
            bindings.update(rule.defaults)
            for var, option in rule.parameters.items():
                bindings[var] = options.literal(option)
            for s, p, o in construct(rule.path, view, bindings):
                if p == RDF.type and s == ctx_node:
                    if (s, p, o) in view:
                        continue
                    inferred.add((s, p, o))
                    classes.append(str(o))
                    inferences.append(Inference(str(s), str(p), str(o), rule.iri))
                    added = True
                elif p == RE.condition:
                    cond = str(o)
                    if cond in known_conditions or denied & broader(cond):
                        continue
                    known_conditions.add(cond)
                    node = URIRef(f"{status}-inferred-{_local(cond)}")
                    inferred.add((status_node, RE.hasAssertion, node))
                    inferred.add((node, RDF.type, RE.ConditionAssertion))
                    inferred.add((node, RE.condition, URIRef(cond)))
                    inferred.add((node, RE.holds, Literal(True)))
                    inferred.add((node, RE.disclosureOrder, Literal(order, datatype=XSD.integer)))
                    inferred.add((node, RE.inferredBy, URIRef(rule.iri)))
                    order += 1
                    inferences.append(Inference(str(node), str(RE.condition), cond, rule.iri))
                    added = True
        if not added:
            break
    return RuleRun(tuple(classes), tuple(inferences), inferred)
