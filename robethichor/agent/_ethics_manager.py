"""The Ethics Manager: the MAPE loop's plan and execute steps.

Plan: on a context change (from the Ethical Context Manager) or a profile
change (from the connector) the Ethics Manager builds the new ``Situation``
and selects the active context profile. Execute: it derives the graded set
for the default contended tasks and hands the resulting ``Party`` to the
Negotiation Manager. All derivation happens here, at the change, so a
negotiation only reads a snapshot that was complete before it started; a
change that arrives during a negotiation applies to the next one.

A plan that fails (an ambiguous active profile, an inconsistent ontology)
raises ``InvalidInputError`` before anything is committed: the connector
answers 422 and the previous profile, status and context stay in force.

No active profile for the current context is not a failure: a profile serves
every context, and the robot may be somewhere the user gave no preferences
for. It is executed with every condition at weight 0 and reported loudly, as
a warning in ``GET /profile/active`` and in the upload's answer, and in the
log. With ``require_active_profile`` it is refused (422) instead, as before.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Protocol

from rdflib import Graph

from robethichor._errors import InvalidInputError
from robethichor._model import GradedSet
from robethichor.negotiation import Party
from robethichor.ontology import (
    ActiveProfile,
    Context,
    Domain,
    Observations,
    Profile,
    Situation,
    Status,
    Translator,
)

from ._context_manager import ContextChange, InferredContext, frozen_strings

__all__ = ["ActiveState", "EthicsManager", "PartyExecutor", "infer_context"]

_log = logging.getLogger(__name__)

_OBSERVED_AT = "https://w3id.org/robethichor/core#observedAt"


def _placeholder_profile() -> Profile:
    """A profile with no context profiles: what the context is does not depend on it."""
    return Profile(graph=Graph(), iri="urn:robethichor:no-profile", user=None,
                   source="<no profile>")


def _placeholder_context(name: str) -> Context:
    """The context node observations describe when no context document was uploaded."""
    return Context(graph=Graph(), iri=f"urn:robethichor:agent:{name}:context",
                   source="<observations>")


def _situation(
    domain: Domain, *, name: str, profile: Profile | None, status: Status | None,
    context: Context | None, observations: Observations | None,
) -> Situation:
    return Situation(
        domain,
        profile=profile if profile is not None else _placeholder_profile(),
        status=status,
        context=context if context is not None else _placeholder_context(name),
        observations=observations,
    )


def infer_context(
    domain: Domain, *, name: str, profile: Callable[[], Profile | None] = lambda: None
) -> Callable[[Status | None, Context | None, Observations | None], InferredContext]:
    """The analyze function of the context manager: the rules applied, the inferred context.

    ``profile`` gives the current profile (only for the user it names, which
    observations about the user are identified with); what the context *is*
    does not depend on the grades.
    """

    def infer(status: Status | None, context: Context | None,
              observations: Observations | None) -> InferredContext:
        if context is None and observations is None:
            return InferredContext()
        situation = _situation(
            domain, name=name, profile=profile(), status=status, context=context,
            observations=observations,
        )
        return inferred_of(situation)

    return infer


def inferred_of(situation: Situation) -> InferredContext:
    """Classes, attributes (without the observation time) and inferences of ``situation``."""
    classes = frozen_strings(situation.context_classes)
    attributes = frozenset(
        (str(p), str(v))
        for p, values in situation.context_attributes.items()
        if str(p) != _OBSERVED_AT
        for v in values
    )
    inferred = frozenset(
        f"{i.predicate} {i.object} ({i.rule})" for i in situation.inferences
    )
    return InferredContext(classes=classes, attributes=attributes, inferred=inferred)


@dataclass(frozen=True)
class ActiveState:
    """What the Ethics Manager executed: the situation, its active profile, the party."""

    situation: Situation
    active: ActiveProfile | None
    graded: GradedSet
    party: Party
    version: int
    prepared: dict[frozenset[str], Party] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()
    #: How this robot reads a peer's terms and tasks (``agent --mapping``); None: only its own.
    translator: Translator | None = None

    def party_for(self, name: str, tasks: Iterable[str] | None) -> Party:
        """The party for ``tasks`` (None or empty: the default contended tasks).

        Parties for the mission's task sets were derived at the change
        (``prepare``); another set is derived here, before its negotiation
        starts, and kept.
        """
        wanted = frozenset(tasks or ())
        if not wanted or wanted == self.graded.tasks:
            return self.party
        found = self.prepared.get(wanted)
        if found is None:
            found = self.prepared[wanted] = _party(name, self.situation, wanted,
                                                   self.translator)
        return found

    def prepare(self, name: str, task_sets: Iterable[Iterable[str]]) -> None:
        """Derive the parties for ``task_sets`` now (the execute step, not a negotiation)."""
        for tasks in task_sets:
            self.party_for(name, tasks)

    def to_json(self) -> dict[str, object]:
        active = self.active
        return {
            "profile": self.graded.profile,
            "context_profile": _text(getattr(active, "context_profile", None)),
            "context_class": _text(getattr(active, "context_class", None)),
            "reason": _text(getattr(active, "reason", None)),
            "tasks": sorted(self.graded.tasks),
            "conditions": len(self.party.conditions),
            "version": self.version,
            "warnings": list(self.warnings),
        }


def _party(name: str, situation: Situation, tasks: frozenset[str] | None,
           translator: Translator | None = None) -> Party:
    """The party for ``tasks``; with a translator, ``tasks`` (a peer's) are read first.

    A translator also adds the peer terms its mappings name to the graded
    set, so an offer in another vocabulary is weighed on arrival by look-up.
    """
    if translator is None:
        graded = situation.graded_set(tasks=tasks)
    else:
        graded = translator.party_graded(situation, tasks)
    return Party(name=name, graded=graded, conditions=situation.conditions)


def _text(value: object) -> str | None:
    return None if value is None else str(value)


class PartyExecutor(Protocol):
    """Where the execute step hands its result: the agent's ``NegotiationManager``."""

    def update(self, state: ActiveState | None) -> None:
        """Negotiate with ``state`` from now on (``None``: the robot cannot negotiate)."""


class EthicsManager:
    """Holds the user's ethical profile; plans and executes on every change.

    ``negotiation`` receives every executed ``ActiveState`` (``update``);
    ``task_sets`` names the contended task sets the mission may negotiate
    about, so their parties are derived at the change too.
    """

    def __init__(
        self,
        domain: Domain,
        *,
        name: str,
        negotiation: PartyExecutor,
        task_sets: Callable[[], Iterable[Iterable[str]]] = lambda: (),
        require_active_profile: bool = False,
        translator: Translator | None = None,
    ) -> None:
        self._domain = domain
        self._translator = translator
        self._require_active = require_active_profile
        self._name = name
        self._negotiation = negotiation
        self._task_sets = task_sets
        self._lock = threading.RLock()
        self._profile: Profile | None = None
        self._change: ContextChange | None = None
        self._active: ActiveState | None = None
        self._version = 0

    @property
    def profile(self) -> Profile | None:
        return self._profile

    @property
    def active(self) -> ActiveState | None:
        return self._active

    def set_profile(self, profile: Profile) -> ActiveState | None:
        """Plan and execute with a new profile; on failure the previous one stays."""
        with self._lock:
            active = self._plan(profile, self._change)
            self._commit(profile, self._change, active)
            return active

    def on_context(self, change: ContextChange) -> None:
        """The context manager's listener: raising vetoes the change."""
        with self._lock:
            active = self._plan(self._profile, change)
            self._commit(self._profile, change, active)

    def _plan(self, profile: Profile | None,
              change: ContextChange | None) -> ActiveState | None:
        if profile is None or change is None or change.status is None:
            return None
        if change.context is None and change.observations is None:
            return None
        situation = _situation(
            self._domain,
            name=self._name,
            profile=profile,
            status=change.status,
            context=change.context,
            observations=change.observations,
        )
        active = situation.active_profile
        warnings: list[str] = []
        if active is None:
            classes = ", ".join(sorted(frozen_strings(situation.context_classes))) or "none"
            message = (f"no active profile for the current context (classes: {classes}): "
                       f"{situation.active_profile_reason}")
            if self._require_active:
                raise InvalidInputError(message)
            warnings.append(message + "; every condition weighs 0")
            _log.warning("no active profile for the current context: every condition weighs 0")
        # The domain's own warnings too (a condition activating nothing, a task listing a
        # disposition twice): every upload's answer says what validate would.
        for v in getattr(self._domain, "warnings", ()):
            warnings.append(f"{self._domain.named_files}: {v.message}")
        documents = (profile, change.status, change.context, change.observations)
        for document in (d for d in documents if d is not None):
            for v in document.warnings:
                warnings.append(f"{document.source}: {v.message}")
        party = _party(self._name, situation, None, self._translator)
        state = ActiveState(situation, active, party.graded, party, self._version + 1,
                            warnings=tuple(warnings), translator=self._translator)
        state.prepare(self._name, self._task_sets())
        return state

    def forget(self) -> None:
        """Drop the profile and the executed state: the robot cannot negotiate until told again."""
        with self._lock:
            self._commit(None, None, None)

    def prepare(self) -> None:
        """The mission changed: derive the parties for its task sets now."""
        with self._lock:
            if self._active is not None:
                self._active.prepare(self._name, self._task_sets())

    def _commit(
        self, profile: Profile | None, change: ContextChange | None,
        active: ActiveState | None,
    ) -> None:
        self._profile = profile
        self._change = change
        if active is not None:
            self._version = active.version
        self._active = active
        self._negotiation.update(active)
        _log.info("active profile v%d executed", self._version)
