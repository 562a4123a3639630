"""The Negotiation Manager: the negotiation service the Mission Controller calls.

It keeps the latest ``Party`` the Ethics Manager executed (a complete
snapshot; a negotiation uses the snapshot it started with, so a context change
during a negotiation applies to the next one), runs the engine over the Zenoh
transport as initiator (``negotiate``) or responder (``serve``), and turns each
session's end into a ``NegotiationRecord``: winner, loser or no agreement, the
decision (proceed or wait, the first-come-first-served fallback's when there
was no agreement or the session failed), the transcript and a one-sided
explanation.

One task set: the initiator sends the contended tasks in its signed HELLO; as
responder this robot negotiates about exactly those (its party for them) or
refuses with a reason, and both records carry the same tasks. Only sessions
whose peer authenticated are recorded, so a flood of forged or replayed
HELLOs never evicts a genuine record.

Privacy: records are redacted. The transcript is this robot's own record
(its own disclosures in full; for the peer's turns only kind, size, our
utility and our decision, never the peer's conditions), the explanation is
written from it, and the session layer has already dropped everything the
peer disclosed when the session ended. Logs carry ids, outcomes and counts,
never conditions.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import OrderedDict
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field, replace
from typing import Protocol

from robethichor._errors import InputError, RobEthiChorError
from robethichor.negotiation import (
    Party,
    Strategy,
    TranscriptEntry,
    explain_one_side,
    strategy_from_name,
    understood_text,
)
from robethichor.transport import Answer, Refusal, SessionResult, valid_name

from ._ethics_manager import ActiveState
from ._json import JsonView
from ._mission_controller import Action, Contention, Decision

__all__ = ["NegotiationManager", "NegotiationRecord", "NotReady"]

_log = logging.getLogger(__name__)


class NotReady(RobEthiChorError):
    """The robot cannot negotiate yet (no profile, status or context): HTTP 409."""

    exit_code = 3
    http_status = 409


#: The reason of a negotiation whose peer never answered (the connector answers 504).
PEER_UNREACHABLE = "peer-unreachable"


def reported_reason(result: SessionResult) -> str:
    """The session's end reason, or ``peer-unreachable`` when the peer never answered.

    A session that timed out, hit its deadline or lost the peer before the handshake fixed a
    starter, with no round played, never heard from the peer: a robot that
    does not exist, is off or is out of reach. Saying so, rather than a
    plain ``timeout``, tells a caller that no negotiation took place.
    """
    reason = str(result.reason)
    if (reason in ("timeout", "deadline", "peer-lost") and result.starter_is_me is None
            and not result.rounds):
        return PEER_UNREACHABLE
    return reason


@dataclass(frozen=True)
class NegotiationRecord:
    """One negotiation as this robot keeps it (redacted; see the module docstring)."""

    id: str
    peer: str
    role: str
    outcome: str | None
    decision: Decision
    fallback: bool
    reason: str
    rounds: int
    starter: str | None
    first_come: str | None
    tasks: tuple[str, ...]
    strategy: str
    seconds: float
    recorded_at: float
    transcript: tuple[JsonView, ...]
    explanation: str
    dropped: dict[str, int] = field(default_factory=dict)
    resource: str | None = None
    action: Action | None = None
    refusal: str | None = None
    authenticated: bool = False
    #: "robethichor" (the authenticated transport) or "ros-compat" (RobEthiChor-ROS's protocol).
    protocol: str = "robethichor"
    #: The warnings of the executed state negotiated with (no active profile, ...): a
    #: record says on what it rests, as the upload's answer did.
    warnings: tuple[str, ...] = ()
    #: How this robot read the contended tasks of another vocabulary (docs/interop.md).
    translations: tuple[JsonView, ...] = ()
    #: (ontology, version) pairs this robot and the peer named in their signed HELLOs.
    ontologies: tuple[tuple[str, str], ...] = ()
    peer_ontologies: tuple[tuple[str, str], ...] = ()

    def to_json(self, *, full: bool = True) -> JsonView:
        data: JsonView = {
            "id": self.id,
            "peer": self.peer,
            "role": self.role,
            "outcome": self.outcome,
            "decision": str(self.decision),
            "fallback": self.fallback,
            "reason": self.reason,
            "rounds": self.rounds,
            "starter": self.starter,
            "first_come": self.first_come,
            "tasks": list(self.tasks),
            "strategy": self.strategy,
            "seconds": self.seconds,
            "recorded_at": self.recorded_at,
            "resource": self.resource,
            "action": None if self.action is None else str(self.action),
            "explanation": self.explanation,
            "dropped": dict(self.dropped),
            "refusal": self.refusal,
            "authenticated": self.authenticated,
            "protocol": self.protocol,
            "warnings": list(self.warnings),
            "translations": [dict(t) for t in self.translations],
            "ontologies": _ontologies_json(self.ontologies),
            "peer_ontologies": _ontologies_json(self.peer_ontologies),
        }
        if full:
            data["transcript"] = list(self.transcript)
        return data

    @classmethod
    def from_json(cls, data: JsonView) -> NegotiationRecord:
        """The record ``to_json`` wrote (the records file keeps records so: ``_records``)."""
        action = data.get("action")
        return cls(
            id=str(data["id"]), peer=str(data["peer"]), role=str(data["role"]),
            outcome=data["outcome"], decision=Decision(data["decision"]),
            fallback=bool(data["fallback"]), reason=str(data["reason"]),
            rounds=int(data["rounds"]), starter=data["starter"],
            first_come=data["first_come"], tasks=tuple(data["tasks"]),
            strategy=str(data["strategy"]), seconds=float(data["seconds"]),
            recorded_at=float(data["recorded_at"]),
            transcript=tuple(data.get("transcript", ())),
            explanation=str(data["explanation"]), dropped=dict(data["dropped"]),
            resource=data["resource"], action=None if action is None else Action(action),
            refusal=data["refusal"], authenticated=bool(data["authenticated"]),
            protocol=str(data["protocol"]), warnings=tuple(data.get("warnings", ())),
            translations=tuple(dict(t) for t in data.get("translations", ())),
            ontologies=_ontologies_of(data.get("ontologies", ())),
            peer_ontologies=_ontologies_of(data.get("peer_ontologies", ())),
        )

    def with_action(self, action: Action) -> NegotiationRecord:
        return replace(self, action=action)


def _ontologies_json(pairs: tuple[tuple[str, str], ...]) -> list[dict[str, str | None]]:
    return [{"ontology": o, "version": v or None} for o, v in pairs]


def _ontologies_of(items: list[JsonView]) -> tuple[tuple[str, str], ...]:
    """What ``_ontologies_json`` wrote (a record from before it holds none)."""
    return tuple((str(i["ontology"]), str(i.get("version") or "")) for i in items)


def _entry_json(entry: TranscriptEntry, *, me: str) -> JsonView:
    """A transcript entry as JSON, with the sender said as ``me``/``peer``."""
    data = entry.as_json()
    data["from"] = "me" if data.get("sender") == me else "peer"
    if data["from"] == "peer":
        data["disclosed"] = []  # the engine never keeps them; make sure nothing slips through
        data["unknown"] = []
    return data


Listener = Callable[[NegotiationRecord], Action | None]


class Journal(Protocol):
    """Where records are kept beyond memory (``_records.AgentRecords``, the records file)."""

    def stored(self, record: NegotiationRecord, party: Party | None) -> None: ...

    def annotated(self, record: NegotiationRecord) -> None: ...

    def forgot(self) -> None: ...

    def restore(self, keep: int) -> list[NegotiationRecord]: ...


class NegotiationTransport(Protocol):
    """What the manager needs of a transport (``robethichor.transport.ZenohTransport``).

    ``protocol`` goes into every record: ``"robethichor"`` for the authenticated
    transport, ``"ros-compat"`` for RobEthiChor-ROS's (``agent --ros-compat``).
    """

    protocol: str

    def negotiate(self, peer: str, *, party: Party, strategy: Strategy, arrival_time: float,
                  timeout: float, tasks: Sequence[str]) -> SessionResult: ...


class NegotiationManager:
    """The negotiation service of one robot over a transport (see the module docstring).

    ``transport`` is a ``robethichor.transport`` Zenoh transport (or anything
    with the same ``negotiate``, see ``NegotiationTransport``); ``strategy`` the
    default strategy name; ``timeout`` the default bound of one negotiation
    in seconds. ``keep`` bounds how many records are stored.
    """

    def __init__(
        self,
        *,
        name: str,
        transport: NegotiationTransport,
        strategy: str = "declared",
        timeout: float = 10.0,
        keep: int = 1000,
        clock: Callable[[], float] = time.time,
    ) -> None:
        self.name = name
        self._transport = transport
        self._strategy = strategy_from_name(strategy)
        self._timeout = timeout
        self._clock = clock
        self._keep = keep
        self._lock = threading.Lock()
        self._state: ActiveState | None = None  # what the Ethics Manager executed
        self._override: Party | None = None  # a party installed for experiments
        self._records: OrderedDict[str, NegotiationRecord] = OrderedDict()
        self._listeners: list[Listener] = []
        self._contention: Callable[[str], Contention] = Contention
        # whether an answered session belongs to a k-party round (its decision is not ours)
        self._claim: Callable[[NegotiationRecord], bool] = lambda record: False
        # peer -> (resource, party) of the session we are answering
        self._answering: dict[str, tuple[str | None, Party]] = {}
        self.session_dropped: dict[str, int] = {}
        self.counts = {"initiated": 0, "answered": 0, "fallback": 0}
        self._journal: Journal | None = None

    def keep_in(self, journal: Journal) -> None:
        """Keep every record in ``journal`` too, and take back the ones it already has."""
        restored = journal.restore(self._keep)
        with self._lock:
            self._journal = journal
            for record in restored:
                self._records[record.id] = record

    # -- from the Ethics Manager (execute) and the experiments --------------------------

    def update(self, state: ActiveState | None) -> None:
        """The Ethics Manager's execute step: the snapshot the next negotiation uses."""
        with self._lock:
            self._state = state
            self._override = None

    def install_party(self, party: Party) -> None:
        """Experiments: negotiate as ``party`` until the Ethics Manager executes again."""
        with self._lock:
            self._override = party

    @property
    def ready(self) -> bool:
        return self._state is not None or self._override is not None

    def _party(self, tasks: Iterable[str] | None) -> Party:
        with self._lock:
            override, state = self._override, self._state
        if override is not None:
            return override
        if state is None:
            raise NotReady(
                f"robot {self.name} cannot negotiate yet: upload a profile and a status and "
                "set a context (PUT /profile, PUT /status, PUT /context or POST /observations)"
            )
        return state.party_for(self.name, tasks)

    def _warnings(self, party: Party | None) -> tuple[str, ...]:
        """The executed state's warnings when ``party`` came from it (not an installed one)."""
        with self._lock:
            state, override = self._state, self._override
        if party is None or state is None or override is not None:
            return ()
        return tuple(state.warnings)

    def check_ready(self, tasks: Iterable[str] | None = None) -> None:
        """``NotReady`` (or the task's ``InputError``) unless a party for ``tasks`` exists."""
        self._party(tasks)

    # -- the Mission Controller's side --------------------------------------------------

    def on_record(self, listener: Listener) -> None:
        """Call ``listener`` with every finished negotiation (initiated or answered)."""
        self._listeners.append(listener)

    def responder_hook(self, contention: Callable[[str], Contention]) -> None:
        """How to answer ``peer``: the contention as our Mission Controller sees it."""
        self._contention = contention

    def round_hook(self, claim: Callable[[NegotiationRecord], bool]) -> None:
        """Who takes an answered session as a pair of a k-party round (``ResourceRounds``).

        A claimed record is stored but not told to the listeners: in a round
        the pairwise winner does not proceed, the resource's grant decides.
        """
        self._claim = claim

    def negotiate(
        self,
        peer: str,
        *,
        tasks: Sequence[str] | None = None,
        arrival: float | None = None,
        strategy: str | None = None,
        timeout: float | None = None,
        resource: str | None = None,
    ) -> NegotiationRecord:
        """Negotiate with ``peer`` now (blocking, bounded by ``timeout``) and store the record."""
        if peer == self.name or not valid_name(peer):
            raise InputError(f"not a peer this agent can negotiate with: {peer!r}", term=peer)
        party = self._party(tasks)
        chosen = self._strategy if strategy is None else strategy_from_name(strategy)
        moment = self._clock() if arrival is None else float(arrival)
        limit = self._timeout if timeout is None else float(timeout)
        began = time.perf_counter()
        result = self._transport.negotiate(
            peer, party=party, strategy=chosen, arrival_time=moment, timeout=limit,
            tasks=tuple(sorted(party.graded.tasks)),
        )
        seconds = time.perf_counter() - began
        self.counts["initiated"] += 1
        return self._store(result, party=party, role=str(result.role), strategy=chosen,
                           seconds=seconds, resource=resource)

    # -- the responder's side ---------------------------------------------------------

    def provide(self, peer: str, tasks: Sequence[str] = ()) -> Answer | Refusal:
        """What the transport needs to answer ``peer`` about ``tasks``: party, strategy, arrival.

        ``tasks`` are the initiator's, and this robot negotiates about exactly
        those: a ``Refusal`` (with its reason) when it cannot, because it is not
        ready or a task is not in its domain. The initiator then records the
        same refusal and waits; neither robot proceeds on it.
        """
        contention = self._contention(peer)
        try:
            # Deriving the graded set for a task this domain does not know fails,
            # naming the task.
            party = self._party(tuple(tasks) or None)
        except RobEthiChorError as error:
            _log.info("refused to negotiate with %s: %s", peer, type(error).__name__)
            return Refusal(_refusal(error, self.name))
        self._answering[peer] = (contention.resource, party)
        arrival = contention.arrival
        return Answer(party, self._strategy, self._clock() if arrival is None else arrival)

    def pending(self, peer: str) -> bool:
        """Whether our Mission Controller has a contended resource pending (a ros-compat answer).

        The RobEthiChor-ROS protocol names no peer and no resource, so in
        ``--ros-compat`` mode a dice is answered only while the mission has a
        step that needs a shared resource.
        """
        return self._contention(peer).resource is not None

    def answered(self, result: SessionResult) -> None:
        """The transport's callback when a session we answered has ended (authenticated)."""
        self.counts["answered"] += 1
        resource, party = self._answering.pop(result.peer, (None, None))
        self._store(result, party=party, role="responder", strategy=self._strategy,
                    seconds=None, resource=resource)

    # -- records ----------------------------------------------------------------------

    def _store(
        self,
        result: SessionResult,
        *,
        party: Party | None,
        role: str,
        strategy: Strategy,
        seconds: float | None,
        resource: str | None,
    ) -> NegotiationRecord:
        """Record a finished session: its record, the listeners' action, the journal."""
        record = self._record_of(result, party=party, role=role, strategy=strategy,
                                 seconds=seconds, resource=resource)
        return self._keep_record(record, party)

    def _record_of(self, result: SessionResult, *, party: Party | None, role: str,
                   strategy: Strategy, seconds: float | None,
                   resource: str | None) -> NegotiationRecord:
        """The redacted record of ``result``, with its one-sided explanation."""
        transcript = tuple(_entry_json(e, me=self.name) for e in result.transcript)
        outcome = None if result.outcome is None else str(result.outcome)
        decision = Decision(str(result.decision))
        labels = party.graded.label if party is not None else (lambda term: term)
        reason = reported_reason(result)
        explanation = explain_one_side(
            me=self.name,
            peer=result.peer,
            outcome=outcome,
            decision=decision,
            reason=reason,
            rounds=result.rounds,
            first_come=result.first_come,
            transcript=result.transcript,
            labels=labels,
            refusal=result.refusal,
        )
        # How this robot read the contended tasks of another vocabulary (agent --mapping):
        # the tasks are the record's anyway; the peer's offered terms stay out of it.
        read = [] if party is None else [
            u for u in party.graded.translations.values() if u.kind == "task"]
        if read:
            explanation += " " + understood_text([(0, u) for u in read], [party], [self.name])
        starter = None
        if result.starter_is_me is not None:
            starter = self.name if result.starter_is_me else result.peer
        tasks = tuple(result.tasks)
        if not tasks and party is not None:
            tasks = tuple(sorted(party.graded.tasks))
        return NegotiationRecord(
            id=result.session_id,
            peer=result.peer,
            role=role,
            outcome=outcome,
            decision=decision,
            fallback=bool(result.fallback),
            reason=reason,
            rounds=int(result.rounds),
            starter=starter,
            first_come=result.first_come,
            tasks=tasks,
            strategy=strategy.name,
            seconds=float(result.ended_at - result.started_at) if seconds is None else seconds,
            recorded_at=self._clock(),
            transcript=transcript,
            explanation=explanation,
            dropped={k: v for k, v in dict(result.dropped).items() if v},
            resource=resource,
            refusal=result.refusal,
            authenticated=result.authenticated,
            protocol=self._transport.protocol,
            warnings=self._warnings(party),
            # The signed HELLOs' vocabularies (a ros-compat result names none).
            translations=tuple(u.as_json() for u in read),
            ontologies=tuple(getattr(result, "vocabulary", ())),
            peer_ontologies=tuple(getattr(result, "peer_vocabulary", ())),
        )

    def _keep_record(self, record: NegotiationRecord, party: Party | None) -> NegotiationRecord:
        """Count, act on (unless a round claims it), store and journal ``record``."""
        if record.fallback:
            self.counts["fallback"] += 1
        for reason, count in record.dropped.items():
            self.session_dropped[reason] = self.session_dropped.get(reason, 0) + count
        claimed = record.role == "responder" and self._claim(record)
        for listener in () if claimed else self._listeners:
            try:
                action = listener(record)
            except Exception:  # a controller's bug must not lose the record
                _log.exception("mission controller failed on negotiation %s", record.id)
                action = None
            if action is not None:
                record = replace(record, action=action)
        with self._lock:
            self._records[record.id] = record
            while len(self._records) > self._keep:
                self._records.popitem(last=False)
            journal = self._journal
        if journal is not None:
            try:
                journal.stored(record, party)
            except Exception:  # a full disk must not lose the negotiation's answer
                _log.exception("keeping negotiation %s in the records file failed", record.id)
        _log.info(
            "negotiation %s with %s: %s, decision %s%s, %d rounds",
            record.id, record.peer, record.outcome or record.reason, record.decision,
            " (fallback)" if record.fallback else "", record.rounds,
        )
        return record

    def annotate(self, negotiation_id: str, action: Action) -> NegotiationRecord:
        """Attach the Mission Controller's action to a stored record."""
        with self._lock:
            record = replace(self._records[negotiation_id], action=action)
            self._records[negotiation_id] = record
            journal = self._journal
        if journal is not None:
            try:
                journal.annotated(record)
            except Exception:
                _log.exception("keeping the action of %s failed", negotiation_id)
        return record

    def record(self, negotiation_id: str) -> NegotiationRecord | None:
        with self._lock:
            return self._records.get(negotiation_id)

    def records(self) -> list[NegotiationRecord]:
        with self._lock:
            return list(self._records.values())

    def forget_records(self) -> None:
        """Drop every stored negotiation ("delete everything"), in the records file too.

        The counters stay.
        """
        with self._lock:
            self._records.clear()
            journal = self._journal
        if journal is not None:
            journal.forgot()


def _refusal(error: RobEthiChorError, name: str) -> str:
    """A refusal reason for the wire: short, naming the robot, never a profile's content."""
    if isinstance(error, NotReady):
        return f"robot {name} is not ready to negotiate (no profile, status or context)"
    if isinstance(error, InputError) and error.term:
        return f"unknown task {error.term}"[:300]
    return f"the robot cannot negotiate about these tasks ({type(error).__name__})"
