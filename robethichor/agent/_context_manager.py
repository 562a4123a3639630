"""The Ethical Context Manager: the MAPE loop's monitor and analyze steps.

Monitor: the context manager receives the user's status and the robot's
context and observations, from the REST connector or from any pluggable
``SensorSource`` (a ROS bridge, a flight-information feed, a simulator).
Analyze: it runs the ontology's rules on them and compares the *inferred*
context (context classes, typed attributes, inferred status conditions) with
the previous one, not the raw documents, so an observation that restates
where the robot already is, or a differently serialized but equal document,
changes nothing. When the inferred context or the status changed, it
publishes a ``ContextChange`` to its listeners (the Ethics Manager plans and
executes from there). A listener may veto a change by raising (an ambiguous
active profile, say): the change is then not committed, so the previous
context stays in force and nothing half-applied is ever visible.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from enum import Enum, StrEnum
from typing import Protocol

from robethichor.ontology import Context, Observations, Status

from ._json import JsonView

__all__ = [
    "ChangeKind",
    "ContextChange",
    "ContextListener",
    "EthicalContextManager",
    "InferredContext",
    "SensorSource",
]

_log = logging.getLogger(__name__)

class ChangeKind(StrEnum):
    """What the connector or a sensor source changed."""

    STATUS = "status"
    CONTEXT = "context"
    OBSERVATIONS = "observations"


@dataclass(frozen=True, slots=True)
class InferredContext:
    """The context as the rules infer it: what the analyze step compares.

    ``classes`` are the context classes (IRIs), ``attributes`` the
    ``(property, value)`` pairs of the context individual (without the
    observation time), ``inferred`` a description of each inference the rules
    made (inferred context classes and status conditions).
    """

    classes: frozenset[str] = frozenset()
    attributes: frozenset[tuple[str, str]] = frozenset()
    inferred: frozenset[str] = frozenset()

    def to_json(self) -> JsonView:
        return {
            "classes": sorted(self.classes),
            "attributes": {p: v for p, v in sorted(self.attributes)},
            "inferences": sorted(self.inferred),
        }


@dataclass(frozen=True, slots=True)
class ContextChange:
    """A change the Ethical Context Manager publishes (the paper's ``/current_context``)."""

    version: int
    kind: ChangeKind
    inferred: InferredContext
    status: Status | None
    context: Context | None
    observations: Observations | None = None


class ContextListener(Protocol):
    """Receives context changes; raising vetoes the change."""

    def on_context(self, change: ContextChange) -> None: ...


class SensorSource(Protocol):
    """A pluggable source of observations (sensors, external services).

    ``run`` is called on a thread of its own and must return soon after
    ``stop`` is set; it hands every new set of observations to ``publish``.
    """

    name: str

    def run(self, publish: Callable[[Observations], object],
            stop: threading.Event) -> None: ...


Infer = Callable[[Status | None, Context | None, Observations | None], InferredContext]


class _Keep(Enum):
    """``_update``'s "leave this document as it is" (``None`` means: drop it)."""

    KEEP = 0


@dataclass
class _State:
    status: Status | None = None
    context: Context | None = None
    observations: Observations | None = None
    inferred: InferredContext = field(default_factory=InferredContext)
    version: int = 0


class EthicalContextManager:
    """Holds status, context and observations; publishes inferred-context changes.

    ``infer(status, context, observations)`` runs the ontology's rules (see
    ``robethichor.agent._ethics_manager.infer_context``); it is a parameter
    so the loop can be exercised without the reasoner.
    """

    def __init__(self, *, infer: Infer) -> None:
        self._infer = infer
        self._lock = threading.RLock()
        self._state = _State()
        self._listeners: list[ContextListener] = []
        self._sources: list[tuple[SensorSource, threading.Thread]] = []
        self._stop = threading.Event()
        self.unchanged = 0  # observations the analyze step found to change nothing

    # -- wiring ---------------------------------------------------------------

    def subscribe(self, listener: ContextListener) -> None:
        with self._lock:
            self._listeners.append(listener)

    def attach(self, source: SensorSource) -> None:
        """Start monitoring ``source`` on a daemon thread until ``stop()``."""

        def publish(observations: Observations) -> ContextChange | None:
            try:
                return self.observe(observations)
            except Exception as error:  # a rejected observation must not stop monitoring
                _log.warning("sensor source %s: observations rejected (%s)", source.name,
                             type(error).__name__)
                return None

        def loop() -> None:
            try:
                source.run(publish, self._stop)
            except Exception:  # a broken sensor must not take the robot down
                _log.exception("sensor source %s failed", source.name)

        thread = threading.Thread(target=loop, name=f"sensor-{source.name}", daemon=True)
        with self._lock:
            self._sources.append((source, thread))
        thread.start()

    def stop(self, *, timeout: float = 2.0) -> None:
        self._stop.set()
        for _, thread in self._sources:
            thread.join(timeout)

    # -- monitor ----------------------------------------------------------------

    def set_status(self, status: Status) -> ContextChange | None:
        return self._update(ChangeKind.STATUS, status=status)

    def set_context(self, context: Context) -> ContextChange | None:
        return self._update(ChangeKind.CONTEXT, context=context)

    def observe(self, observations: Observations) -> ContextChange | None:
        """Take a new set of observations (it replaces the previous set)."""
        return self._update(ChangeKind.OBSERVATIONS, observations=observations)

    # -- analyze and publish ----------------------------------------------------

    def _update(
        self,
        kind: ChangeKind,
        *,
        status: Status | None | _Keep = _Keep.KEEP,
        context: Context | None | _Keep = _Keep.KEEP,
        observations: Observations | None | _Keep = _Keep.KEEP,
    ) -> ContextChange | None:
        with self._lock:
            old = self._state
            new_status = old.status if isinstance(status, _Keep) else status
            new_context = old.context if isinstance(context, _Keep) else context
            new_obs = old.observations if isinstance(observations, _Keep) else observations
            inferred = self._infer(new_status, new_context, new_obs)
            changed = inferred != old.inferred or kind is ChangeKind.STATUS or old.version == 0
            candidate = _State(new_status, new_context, new_obs, inferred, old.version)
            if not changed:
                # Same inferred context: keep the new documents, publish nothing.
                self._state = candidate
                self.unchanged += 1
                return None
            change = ContextChange(
                version=old.version + 1,
                kind=kind,
                inferred=inferred,
                status=new_status,
                context=new_context,
                observations=new_obs,
            )
            for listener in self._listeners:
                listener.on_context(change)  # may raise: nothing committed
            candidate.version = change.version
            self._state = candidate
            _log.info("context v%d published after a %s change", change.version, kind)
            return change

    def forget_user(self) -> None:
        """Drop the user's status and observations ("delete everything" in the app).

        The robot's own context (where it is) stays: it describes the robot,
        not the user. Listeners are not asked: the Ethics Manager forgets too.
        """
        with self._lock:
            old = self._state
            self._state = _State(context=old.context,
                                 inferred=self._infer(None, old.context, None),
                                 version=old.version + 1)

    # -- views ------------------------------------------------------------------

    @property
    def inferred(self) -> InferredContext:
        return self._state.inferred

    @property
    def version(self) -> int:
        return self._state.version

    @property
    def status(self) -> Status | None:
        return self._state.status

    @property
    def context(self) -> Context | None:
        return self._state.context

    @property
    def observations(self) -> Observations | None:
        return self._state.observations

    def has(self) -> dict[str, bool]:
        state = self._state
        return {
            "status": state.status is not None,
            "context": state.context is not None,
            "observations": state.observations is not None,
        }


def frozen_strings(values: Iterable[object]) -> frozenset[str]:
    """``frozenset`` of ``str(v)``: IRIs and literals compared by their text."""
    return frozenset(str(v) for v in values)
