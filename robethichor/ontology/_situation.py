"""``Situation``: one robot's user, profile, status and context, and what follows from them.

A situation is immutable: a new context (the robot moved, time passed) is a
new situation made with ``with_context``, which reuses everything that did
not change — the domain's cached facts, the profile's cached weights per
context profile — so deriving the active profile and the graded set again
costs the rules and one small selection query, never a recomputation of the
weights. The negotiation engine reads ``conditions`` and ``graded_set()``
and never touches RDF.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable, Hashable, Iterable, Mapping
from dataclasses import dataclass
from functools import cached_property
from typing import TypedDict, TypeVar, cast
from weakref import WeakKeyDictionary

from rdflib import Graph, Literal, URIRef
from rdflib.term import Node

from robethichor._errors import InputError
from robethichor._model import GradedSet, StatusCondition

from ._domain import Domain
from ._loading import Context, Observations, Profile, Status
from ._namespaces import RDF, RDFS, RE
from ._rules import Inference, RuleOptions, RuleRun, rules_for, run_rules
from ._selection import ActiveProfile, graded_set_for, select_active_profile, unweighted
from ._sparql import Triple, scratch, select

__all__ = ["ObservedFact", "Situation"]

_NO_STATUS = "urn:robethichor:no-status"

_Answer = TypeVar("_Answer")


class _DomainAnswers:
    """Query answers that depend on the domain and a few triples of a document, per domain.

    A robot reports a new context many times a second, and each is a new
    ``Context`` and a new clock ``Observations``; what their nodes are
    (context or user) and which context classes they assert follow from a
    handful of their triples and the domain, which stay the same from one
    report to the next. The answer is kept under those triples (the key
    says exactly which), for as long as the domain lives, at most
    ``size`` keys per domain.
    """

    def __init__(self, size: int = 256) -> None:
        self._size = size
        self._lock = threading.Lock()
        # object: each key's answer is the type its ``make`` returned, read back by that key
        self._domains: WeakKeyDictionary[Domain, OrderedDict[Hashable, object]] = (
            WeakKeyDictionary())

    def get(self, domain: Domain, key: Hashable, make: Callable[[], _Answer]) -> _Answer:
        with self._lock:
            kept = self._domains.setdefault(domain, OrderedDict())
            if key in kept:
                kept.move_to_end(key)
                return cast(_Answer, kept[key])  # stored by make() under this key
        found = make()
        with self._lock:
            kept[key] = found
            if len(kept) > self._size:
                kept.popitem(last=False)
        return found


_ANSWERS = _DomainAnswers()


def _empty_status() -> Status:
    return Status(graph=scratch(), iri=_NO_STATUS, user=None, source="<no status>")


@dataclass(frozen=True, slots=True)
class ObservedFact:
    """One observed value (``subject predicate value``) and the rules that fired reading it."""

    subject: str
    predicate: str
    value: str
    used_by: tuple[str, ...]


class _Parts(TypedDict):
    """A situation's documents and options, as ``Situation`` takes them (``with_*``)."""

    profile: Profile
    status: Status | None
    context: Context
    observations: Observations | None
    rule_options: RuleOptions


class Situation:
    """What a robot knows about its user here and now (see docs/architecture.md).

    ``status`` may be ``None`` (nothing asserted; rules may still infer).
    ``observations`` describe the context and the user of this situation:
    their context node (typed with a context class, located somewhere or
    carrying context attributes) and their user node (typed ``re:User`` or
    carrying a property whose domain is ``re:User``) are identified with the
    situation's context and user.
    """

    def __init__(
        self,
        domain: Domain,
        *,
        profile: Profile,
        status: Status | None,
        context: Context,
        observations: Observations | None = None,
        rule_options: RuleOptions | None = None,
    ) -> None:
        self.domain = domain
        self.profile = profile
        self.status = status if status is not None else _empty_status()
        self.context = context
        self.observations = observations
        self.rule_options = rule_options or RuleOptions()
        self._graded: dict[frozenset[str], GradedSet] = {}
        self._frozen = True

    def __setattr__(self, name: str, value: object) -> None:
        # Immutable once built: callers make a new situation with with_*(),
        # which is what keeps every cached derivation valid.
        if getattr(self, "_frozen", False):
            raise AttributeError(f"Situation is immutable; use with_{name}() instead")
        object.__setattr__(self, name, value)

    def __repr__(self) -> str:
        return (
            f"Situation(profile={self.profile.source!r}, status={self.status.source!r}, "
            f"context={self.context.source!r})"
        )

    def _parts(self) -> _Parts:
        return {
            "profile": self.profile,
            "status": self.status if self.status.iri != _NO_STATUS else None,
            "context": self.context,
            "observations": self.observations,
            "rule_options": self.rule_options,
        }

    def with_profile(self, profile: Profile) -> Situation:
        parts = self._parts()
        parts["profile"] = profile
        return Situation(self.domain, **parts)

    def with_status(self, status: Status | None) -> Situation:
        parts = self._parts()
        parts["status"] = status
        return Situation(self.domain, **parts)

    def with_context(self, context: Context) -> Situation:
        parts = self._parts()
        parts["context"] = context
        return Situation(self.domain, **parts)

    def with_observations(self, observations: Observations | None) -> Situation:
        parts = self._parts()
        parts["observations"] = observations
        return Situation(self.domain, **parts)

    # -- who and where ---------------------------------------------------------

    @property
    def user(self) -> str | None:
        """The user's IRI: the status's ``re:statusOf``, else the profile's ``re:profileOf``.

        When neither names one, the user the observations describe (so that
        rules about the user still apply to observations alone).
        """
        return self.status.user or self.profile.user or self._observed_user

    @cached_property
    def _observation_roles(self) -> tuple[tuple[URIRef, str], ...]:
        """(node, "context" | "user") for the observations' nodes, cached per observations."""
        if self.observations is None:
            return ()
        cache = self.observations._cache
        roles: tuple[tuple[URIRef, str], ...] | None = cache.get("roles")
        if roles is None:
            graph = self.observations.graph
            # A literal only ever fills an unprojected ?value of observation_nodes.rq
            # (a type, a location, an attribute's value), never a node or a class:
            # the roles follow from the triples with their literals left out, so
            # the bridge's clock, a new time each message, asks the query once.
            shape = frozenset(
                (s, p, None if isinstance(o, Literal) else o) for s, p, o in graph
            )
            roles = cache["roles"] = _ANSWERS.get(self.domain, ("roles", shape),
                                                  lambda: self._roles(graph))
        return roles

    def _roles(self, graph: Graph) -> tuple[tuple[URIRef, str], ...]:
        rows = select("observation_nodes", [graph, self.domain.graph])
        return tuple(sorted((r.node, str(r.role)) for r in rows))

    @property
    def _observed_user(self) -> str | None:
        users = [str(node) for node, role in self._observation_roles if role == "user"]
        return users[0] if users else None

    @cached_property
    def _observed(self) -> Graph | None:
        """The observations with their context and user nodes renamed to the situation's."""
        if self.observations is None:
            return None
        user = self.user
        key = ("aligned", self.context.iri, user)
        cache = self.observations._cache
        kept: Graph | None = cache.get(key)
        if kept is not None:
            return kept
        rename: dict[URIRef, URIRef] = {}
        for node, role in self._observation_roles:
            if role == "context":
                rename[node] = URIRef(self.context.iri)
            elif user is not None:
                rename.setdefault(node, URIRef(user))
        aligned = scratch()
        for s, p, o in self.observations.graph:
            aligned.add((rename.get(s, s) if isinstance(s, URIRef) else s, p,
                         rename.get(o, o) if isinstance(o, URIRef) else o))
        cache[key] = aligned
        return aligned

    def _data(self) -> list[Graph]:
        graphs = [self.domain.graph, self.status.graph, self.context.graph]
        if self._observed is not None:
            graphs.append(self._observed)
        return graphs

    @cached_property
    def _rules(self) -> RuleRun:
        asserted = {a.condition: a.holds for a in self.status.assertions}
        orders = [a.order for a in self.status.assertions if a.holds and a.order is not None]
        return run_rules(
            self._data(),
            ctx=self.context.iri,
            user=self.user,
            status=self.status.iri,
            asserted=asserted,
            broader=lambda c: self.domain.broader.get(c, frozenset({c})),
            next_order=max(orders, default=0) + len(
                [a for a in self.status.assertions if a.holds and a.order is None]
            ) + 1,
            options=self.rule_options,
        )

    @cached_property
    def asserted_context_classes(self) -> tuple[str, ...]:
        """The context classes the context (or the observations) state.

        The answer follows from the context node's types, the
        ``rdfs:subClassOf`` triples of the context and the observations, and
        the domain's context hierarchy, so it is kept per domain under those
        (``_DomainAnswers``): a new reading at a known place asks no query.
        """
        ctx = URIRef(self.context.iri)
        sources = [g for g in (self.context.graph, self._observed) if g is not None]
        types = frozenset(o for g in sources for o in g.objects(ctx, RDF.type))
        declared = frozenset(t for g in sources for t in g.triples((None, RDFS.subClassOf, None)))
        return _ANSWERS.get(self.domain, ("asserted", types, declared),
                            lambda: self._asserted(types, declared))

    def _asserted(self, types: frozenset[Node], declared: frozenset[Triple]) -> tuple[str, ...]:
        node = URIRef("urn:robethichor:situation:context")  # the answer is the same for any node
        view = scratch()  # a handful of triples: cheaper than a view over several graphs
        view += self.domain.context_hierarchy
        view += ((node, RDF.type, t) for t in types)
        view += declared
        rows = select("context_classes", view, {"ctx": node})
        return tuple(sorted({str(r.cls) for r in rows}))

    @property
    def context_classes(self) -> tuple[str, ...]:
        """Every class of the context: asserted ones, then inferred ones."""
        asserted = self.asserted_context_classes
        return asserted + tuple(c for c in self._rules.context_classes if c not in asserted)

    @cached_property
    def context_attributes(self) -> Mapping[str, tuple[str, ...]]:
        """Context attribute IRI -> its values (lexical forms), from context and observations."""
        out: dict[str, list[str]] = {}
        ctx = URIRef(self.context.iri)
        for row in select("context_facts", self._data(), {"ctx": ctx}):
            out.setdefault(str(row.p), []).append(str(row.o))
        return {p: tuple(sorted(v)) for p, v in sorted(out.items())}

    @property
    def inferences(self) -> tuple[Inference, ...]:
        """Every fact the rules inferred, with the rule that made it."""
        return self._rules.inferences

    @cached_property
    def observed_facts(self) -> tuple[ObservedFact, ...]:
        """The observed values about this user and context, with the fired rules that read them.

        Every literal the observations state about the user or the context,
        and every literal of the context file that a rule which fired reads
        (``Rule.reads``): what ``explain`` shows beside the inferences, so a
        heart rate or a boarding time that made a condition true is in view.
        """
        fired = {i.rule for i in self.inferences}
        reads: dict[str, set[str]] = {}
        for rule in rules_for(self.domain, self.rule_options):
            if rule.iri in fired:
                for predicate in rule.reads:
                    reads.setdefault(predicate, set()).add(rule.iri)
        nodes = {URIRef(self.context.iri)} | ({URIRef(self.user)} if self.user else set())
        found: dict[tuple[str, str, str], ObservedFact] = {}
        for graph, always in ((self._observed, True), (self.context.graph, False)):
            if graph is None:
                continue
            for s, p, o in graph:
                if s not in nodes or not isinstance(o, Literal):
                    continue
                used = tuple(sorted(reads.get(str(p), ())))
                if always or used:
                    found.setdefault((str(s), str(p), str(o)),
                                     ObservedFact(str(s), str(p), str(o), used))
        return tuple(found[k] for k in sorted(found))

    # -- the user's conditions -------------------------------------------------

    @cached_property
    def conditions(self) -> tuple[StatusCondition, ...]:
        """The true conditions, asserted then inferred, in disclosure order."""
        out: list[StatusCondition] = []
        seen: set[str] = set()
        last = 0
        for a in self.status.assertions:
            if not a.holds or a.condition in seen:
                continue
            seen.add(a.condition)
            order = a.order if a.order is not None else last + 1
            last = max(last, order)
            out.append(StatusCondition(a.condition, order, a.disclosable, a.inferred_by))
        inferred = self._rules.graph
        for inference in self._rules.inferences:
            if inference.predicate != str(RE.condition) or inference.object in seen:
                continue
            seen.add(inference.object)
            stated = inferred.value(URIRef(inference.subject), RE.disclosureOrder)
            if not isinstance(stated, Literal):  # run_rules states one for every condition
                raise TypeError(f"rule {inference.rule} inferred no re:disclosureOrder")
            out.append(StatusCondition(inference.object, int(stated), True, inference.rule))
        return tuple(sorted(out, key=lambda c: (c.order, c.term)))

    # -- profile and weights ---------------------------------------------------

    @cached_property
    def _active(self) -> tuple[ActiveProfile | None, str]:
        return select_active_profile(
            self.domain,
            self.profile,
            ctx=self.context.iri,
            classes=self.context_classes,
            extra=self.context.graph,
            context_source=self.context.source,
        )

    @property
    def active_profile(self) -> ActiveProfile | None:
        """The context profile in force, or ``None`` when none applies (see the reason)."""
        return self._active[0]

    @property
    def active_profile_reason(self) -> str:
        """Why this context profile is active, or why none is."""
        return self._active[1]

    def resolve_tasks(self, tasks: Iterable[str] | None) -> frozenset[str]:
        """Task IRIs for ``tasks`` (IRIs, prefixed or local names); the defaults for None."""
        if tasks is None:
            return self.domain.default_tasks
        resolved = frozenset(self.domain.resolve_task(t) for t in tasks)
        if not resolved:
            raise InputError("no contended task given")
        return resolved

    def graded_set(self, tasks: Iterable[str] | None = None) -> GradedSet:
        """The weight of every known condition under the active profile for ``tasks``.

        Cached: the same situation and tasks always return the same object.
        """
        key = self.resolve_tasks(tasks)
        found = self._graded.get(key)
        if found is None:
            active = self.active_profile
            if active is None:
                found = unweighted(self.domain, key)
            else:
                found = graded_set_for(self.domain, self.profile, active, key)
            self._graded[key] = found
        return found
