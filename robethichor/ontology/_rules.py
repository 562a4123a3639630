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
"""

from __future__ import annotations

import re as _re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import timedelta
from decimal import Decimal
from functools import lru_cache
from pathlib import Path

from rdflib import Graph, Literal, URIRef
from rdflib.plugins.sparql.sparql import Query

from robethichor._errors import InputError
from robethichor._resources import data_dir

from ._namespaces import RDF, RE, XSD
from ._sparql import prepared_file, scratch, union

__all__ = ["RULES_NS", "Inference", "Rule", "RuleOptions", "RuleRun", "load_rules", "run_rules"]

RULES_NS = "https://w3id.org/robethichor/rules#"
_MAX_ROUNDS = 20


@dataclass(frozen=True, kw_only=True)
class RuleOptions:
    """The parameters of the bundled rules (bound into the rules as variables).

    ``rules_dir`` replaces the bundled ``rules/`` folder by another one.
    """

    rushing_margin: timedelta = timedelta(minutes=45)
    boarding_margin: timedelta = timedelta(minutes=20)
    elderly_age: int = 65
    fever_celsius: Decimal = Decimal("38.0")
    rules_dir: Path | None = None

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

    @property
    def name(self) -> str:
        return self.path.stem

    @property
    def query(self) -> Query:
        return prepared_file(self.path)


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


def _header(text: str) -> tuple[str, dict[str, str]]:
    lines: list[str] = []
    params: dict[str, str] = {}
    for line in text.splitlines():
        if not line.startswith("#"):
            break
        lines.append(line.lstrip("# ").rstrip())
        match = _PARAM.match(line)
        if match:
            params[match.group(1)] = match.group(2)
    return "\n".join(lines), params


@lru_cache(maxsize=8)
def _load_rules(folder: Path) -> tuple[Rule, ...]:
    rules = []
    for path in sorted(folder.glob("*.rq")):
        description, params = _header(path.read_text(encoding="utf-8"))
        for option in params.values():
            if option not in RuleOptions.__dataclass_fields__:
                raise InputError(f"rule parameter names unknown option {option!r}", source=path)
        rules.append(Rule(RULES_NS + path.stem, path, description, params))
        try:
            rules[-1].query  # noqa: B018 - prepare now so a bad rule fails at load
        except Exception as error:
            raise InputError(f"malformed rule: {error}", source=path) from None
    return tuple(rules)


def load_rules(options: RuleOptions | None = None) -> tuple[Rule, ...]:
    """The rules of ``options.rules_dir`` (default: the bundled ``rules/``), prepared once."""
    folder = Path(options.rules_dir if options and options.rules_dir else data_dir("rules"))
    if not folder.is_dir():
        raise InputError("no such rules folder", source=folder)
    return _load_rules(folder.resolve())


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
    """Run every rule over ``data`` (domain, status, context, observations) to a fixpoint.

    ``asserted`` maps each condition the user asserted to its truth value and
    ``broader`` gives a condition with its broader ones (called only when a
    rule infers a condition): together they decide what the user has already
    said, which no rule overrides.
    """
    options = options or RuleOptions()
    rules = load_rules(options)
    inferred = scratch()
    view = union([*data, inferred])
    ctx_node, status_node = URIRef(ctx), URIRef(status)
    base: dict[str, object] = {"ctx": ctx_node, "status": status_node}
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
            for var, option in rule.parameters.items():
                bindings[var] = options.literal(option)
            for s, p, o in view.query(rule.query, initBindings=bindings):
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
