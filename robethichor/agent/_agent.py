"""The agent: one robot's RobEthiChor components, wired, and the operations the connector exposes.

``Agent`` wires the paper's components for one robot: the Ethical Context
Manager (status, context, observations; monitor and analyze), the Ethics
Manager (profile; plan and execute), the Negotiation Manager (over a
transport) and a Mission Controller. The REST connector (``_connector``)
serves these operations and the process (``_process``) opens the transport
and the server; this module imports neither, so the data flows one way:
agent ← connector ← process.

Documents uploaded over HTTP are loaded from memory (``ontology.Document``):
a user's profile or status is never written to disk. Each kind of document
is loaded with a fixed base per agent, which keeps the IRIs minted for the
paper's JSON stable from one upload to the next.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import threading
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from enum import StrEnum
from typing import Protocol

from robethichor import ontology
from robethichor._errors import InputError, InvalidInputError
from robethichor._model import GradedSet, StatusCondition
from robethichor.negotiation import Party

from ._context_manager import EthicalContextManager
from ._ethics_manager import ActiveState, EthicsManager, infer_context
from ._json import JsonView
from ._mission_controller import (
    Action,
    Contention,
    Decision,
    Goal,
    MissionController,
    ScenarioController,
    resolve_contention,
)
from ._negotiation_manager import NegotiationManager, NegotiationRecord, NegotiationTransport
from ._records import AgentRecords
from ._round_records import Hold, RoundRecord, StatementLink
from ._rounds import ResourceRounds

__all__ = [
    "Agent",
    "AgentTransport",
    "DocumentKind",
    "MediaType",
    "check_party",
    "party_from_json",
    "party_to_json",
]

_log = logging.getLogger(__name__)


class MediaType(StrEnum):
    """The document formats an upload may use."""

    TURTLE = "text/turtle"
    JSON_LD = "application/ld+json"
    JSON = "application/json"


class DocumentKind(StrEnum):
    """What an upload is."""

    PROFILE = "profile"
    STATUS = "status"
    CONTEXT = "context"
    OBSERVATIONS = "observations"


class AgentTransport(NegotiationTransport, Protocol):
    """What the agent reads of its transport besides negotiating (``ZenohTransport``)."""

    @property
    def authenticated(self) -> bool: ...

    @property
    def dropped(self) -> Mapping[str, int]: ...

    def alive_peers(self) -> Iterable[str]: ...


#: What an upload loads to.
_Document = ontology.Profile | ontology.Status | ontology.Context | ontology.Observations

_FORMAT = {MediaType.TURTLE: "turtle", MediaType.JSON_LD: "json-ld", MediaType.JSON: "json"}


class Agent:
    """One robot's RobEthiChor components and the operations the connector exposes."""

    version = "0.1.0"

    def __init__(
        self,
        *,
        name: str,
        domain: ontology.Domain,
        transport: AgentTransport,
        strategy: str = "declared",
        timeout: float = 10.0,
        mission: MissionController | None = None,
        experiments: bool = False,
        require_active_profile: bool = False,
        link: StatementLink | None = None,
        margin: float = 0.2,
        on_hold: Callable[[str, RoundRecord, Hold], None] | None = None,
        records: AgentRecords | None = None,
        translator: ontology.Translator | None = None,
    ) -> None:
        self.name = name
        self.domain = domain
        self.transport = transport
        self.experiments = experiments
        self.mission: MissionController = mission or ScenarioController()
        #: What this robot speaks: its loaded ontologies and their versions, named in
        #: every signed HELLO and shown by /health (docs/interop.md).
        self.vocabulary = domain.ontologies
        set_vocabulary = getattr(transport, "set_vocabulary", None)
        if callable(set_vocabulary):
            set_vocabulary(self.vocabulary)
        self.negotiation_manager = NegotiationManager(
            name=name, transport=transport, strategy=strategy, timeout=timeout,
        )
        # The records file (agent --records): records survive restarts and are co-signed.
        self.records = records
        if records is not None:
            self.negotiation_manager.keep_in(records)
        self.ethics_manager = EthicsManager(
            domain, name=name, negotiation=self.negotiation_manager,
            task_sets=self._mission_task_sets, require_active_profile=require_active_profile,
            translator=translator,
        )
        self.context_manager = EthicalContextManager(
            infer=infer_context(domain, name=name, profile=lambda: self.ethics_manager.profile)
        )
        self.context_manager.subscribe(self.ethics_manager)
        self.negotiation_manager.responder_hook(self.mission.contention_with)
        self.negotiation_manager.on_record(self._on_answered)
        # k-party rounds at resources: only with signed statements (an identity)
        self.rounds: ResourceRounds | None = None
        self._link = link
        if link is not None:
            if records is not None:
                on_hold = _journal_holds(records, on_hold, getattr(link, "grant_frame", None))
            self.rounds = ResourceRounds(name=name, manager=self.negotiation_manager, link=link,
                                         margin=margin, pair_timeout=timeout, on_hold=on_hold)
            self.negotiation_manager.round_hook(self.rounds.claim)
        self._upload_lock = threading.Lock()
        self.started_at = time.time()

    def _mission_task_sets(self) -> list[tuple[str, ...]]:
        tasks = getattr(self.mission, "tasks", ())
        return [t.ethical_tasks for t in tasks if getattr(t, "ethical_tasks", ())]

    def close(self) -> None:
        if self.rounds is not None:
            self.rounds.close()  # a holder stops using the resource and releases it
        self.context_manager.stop()
        if self.records is not None:
            self.records.close()

    # -- uploads ----------------------------------------------------------------------

    def _load(self, kind: DocumentKind, body: bytes, media: MediaType) -> _Document:
        # In memory: the body never reaches the disk. Errors name "request body".
        upload = ontology.Document(body, format=_FORMAT[media], source="request body")
        # One base per agent and kind: the same IRIs for the paper's JSON on every upload.
        base = f"urn:robethichor:agent:{self.name}:{kind}"
        document: _Document
        if kind is DocumentKind.PROFILE:
            document = ontology.load_profile(upload, domain=self.domain, base=base)
        elif kind is DocumentKind.STATUS:
            document = ontology.load_status(upload, domain=self.domain, base=base)
        elif kind is DocumentKind.CONTEXT:
            document = ontology.load_context(upload, domain=self.domain, base=base)
        else:
            document = ontology.load_observations(upload, domain=self.domain, base=base)
        # Later messages (an ambiguous active profile, say) name the upload.
        return dataclasses.replace(document, source=f"the uploaded {kind}")

    def upload(self, kind: DocumentKind, body: bytes, media: MediaType) -> JsonView:
        """Load, validate and apply one document; on any error nothing changes.

        Loading and validating happen before the lock is taken (they read
        only the body: no network, no file), so a slow upload never blocks
        another; the lock only orders the changes applied.
        """
        document = self._load(kind, body, media)
        with self._upload_lock:
            # The loaded type follows the kind (``_load``): the type says which to apply.
            if isinstance(document, ontology.Profile):
                self.ethics_manager.set_profile(document)
            elif isinstance(document, ontology.Status):
                self.context_manager.set_status(document)
            elif isinstance(document, ontology.Context):
                self.context_manager.set_context(document)
            else:
                self.context_manager.observe(document)
        _log.info("%s accepted (%d bytes, %s)", kind, len(body), media)
        active = self.active_json()
        # Every warning reaches the uploader: the document's own, the domain's, and
        # (once the robot can negotiate) the executed state's; each said once.
        found = [f"{document.source}: {v.message}" for v in document.warnings]
        found += [f"{self.domain.named_files}: {v.message}" for v in self.domain.warnings]
        found += (active.get("active") or {}).get("warnings", [])
        return {"accepted": str(kind), "context": self.context_json(), "active": active,
                "warnings": list(dict.fromkeys(found))}

    def set_party_json(self, body: bytes) -> JsonView:
        """Experiments: install a precomputed party (see ``party_to_json``).

        The party is checked against this agent's domain first (``check_party``),
        so a typo, a term of another domain or a malformed grade is refused
        (422) and the party in force stays.
        """
        party = party_from_json(body, name=self.name)
        check_party(party, self.domain)
        self.negotiation_manager.install_party(party)
        return {"installed": True, "conditions": len(party.conditions)}

    # -- views ------------------------------------------------------------------------

    def context_json(self) -> JsonView:
        data = self.context_manager.inferred.to_json()
        data["version"] = self.context_manager.version
        data["has"] = self.context_manager.has()
        data["unchanged_observations"] = self.context_manager.unchanged
        return data

    def active_json(self) -> JsonView:
        active: ActiveState | None = self.ethics_manager.active
        if active is None:
            has = self.context_manager.has()
            missing = [] if has["status"] else ["status"]
            if not (has["context"] or has["observations"]):
                missing.append("context")
            if self.ethics_manager.profile is None:
                missing.insert(0, "profile")
            return {"active": None, "missing": missing}
        return {"active": active.to_json(), "missing": []}

    def health(self) -> JsonView:
        """The authenticated view of ``GET /health`` (the public one says only "ok")."""
        stats = _transport_stats(self.transport)
        return {
            "status": "ok",
            "name": self.name,
            "authenticated": bool(self.transport.authenticated),
            # "ros-compat" for RobEthiChor-ROS's unauthenticated protocol (agent --ros-compat).
            "protocol": self.transport.protocol,
            "ready": self.negotiation_manager.ready,
            "uptime": round(time.time() - self.started_at, 3),
            "negotiations": dict(self.negotiation_manager.counts),
            "dropped": self._dropped(stats),
            "peers": stats["peers"],
            "holding": [] if self.rounds is None else self.rounds.holding(),
            "ontologies": [{"ontology": o, "version": v or None} for o, v in self.vocabulary],
        }

    def _dropped(self, stats: JsonView) -> dict[str, int]:
        """Every dropped message: before any session (transport) and inside sessions."""
        total: dict[str, int] = {}
        for source in (stats["dropped"], self.negotiation_manager.session_dropped):
            for reason, count in source.items():
                total[reason] = total.get(reason, 0) + int(count)
        total["total"] = sum(total.values())
        return total

    def statements_dropped(self) -> dict[str, int]:
        """Statements from resources that did not open (forged, untrusted, malformed)."""
        return {} if self._link is None else dict(self._link.dropped)

    # -- mission and negotiation ------------------------------------------------------

    def set_goal(self, goal: str, parameters: dict[str, str]) -> JsonView:
        tasks = self.mission.plan(Goal(goal, dict(parameters)))
        self.ethics_manager.prepare()
        return {
            "goal": goal,
            "tasks": [
                {"name": t.name, "resource": t.resource, "ethical_tasks": list(t.ethical_tasks),
                 "alternative": t.alternative}
                for t in tasks
            ],
        }

    def negotiate(
        self,
        peer: str | None = None,
        *,
        tasks: Sequence[str] | None = None,
        resource: str | None = None,
        strategy: str | None = None,
        arrival: float | None = None,
        timeout: float | None = None,
        use_for: float | None = None,
    ) -> JsonView:
        """``POST /negotiations``: with a peer, the Mission Controller resolves the contention
        with it (the paper's bilateral protocol); with a resource and no peer, the robot
        joins that resource's k-party round (``join``)."""
        if peer is None:
            if resource is None:
                raise InputError("give a peer (a bilateral negotiation) or a resource (join "
                                 "its round)", term="peer")
            if strategy is not None or arrival is not None:
                raise InputError("in a round the resource's arrival clock and the agent's "
                                 "strategy apply: drop strategy and arrival", term="resource")
            return self.join(resource, tasks=tasks, timeout=timeout, use_for=use_for)
        if use_for is not None:
            raise InputError("use_for goes with a resource's round (no peer)", term="use_for")
        service = _BoundService(self.negotiation_manager, strategy=strategy, timeout=timeout)
        contention = Contention(
            peer=peer, resource=resource, tasks=tuple(tasks) if tasks else None, arrival=arrival,
        )
        action, record = resolve_contention(self.mission, service, contention)
        record = self.negotiation_manager.annotate(record.id, action)
        return record.to_json()

    # -- k-party rounds at a resource ------------------------------------------------

    def _rounds(self) -> ResourceRounds:
        if self.rounds is None:
            raise InputError("this agent joins no rounds at resources: it runs without an "
                             "identity (--insecure or --ros-compat), and statements must be "
                             "signed", term="resource")
        return self.rounds

    def join(self, resource: str, *, tasks: Sequence[str] | None = None,
             timeout: float | None = None, use_for: float | None = None) -> JsonView:
        """Join ``resource``'s round; the answer once the order is known (or the timeout).

        The Ethics Manager's party must be ready, as for a bilateral negotiation,
        before the robot asks: a robot that cannot negotiate would only lose
        every pair by first come.
        """
        rounds = self._rounds()
        self.negotiation_manager.check_ready(tasks)
        limit = 30.0 if timeout is None else float(timeout)
        record = rounds.join(resource, tasks=tuple(tasks or ()), timeout=limit, use_for=use_for)
        return record.to_json(self.name)

    def release(self, resource: str) -> JsonView:
        """``POST /resources/{name}/release``: stop using it and hand it on."""
        return self._rounds().release(resource).to_json(self.name)

    def _on_answered(self, record: NegotiationRecord) -> Action | None:
        if record.role != "responder":
            return None
        return self.mission.on_outcome(Decision(str(record.decision)), resource=record.resource)

    def negotiation(self, negotiation_id: str) -> JsonView | None:
        found = self.negotiation_manager.record(negotiation_id)
        if found is not None:
            return found.to_json()
        kept = None if self.rounds is None else self.rounds.record(negotiation_id)
        return None if kept is None else kept.to_json(self.name)

    def proof(self, negotiation_id: str) -> JsonView | None:
        """``GET /negotiations/{id}/proof``: the co-signed outcome, once both robots signed.

        ``None`` when the negotiation is not known; ``{"pending": true}``
        before the peer's signature arrived; ``{"unconfirmed": reason}`` when
        it never will (the robots disagree, or the peer did not answer).
        """
        if self.negotiation_manager.record(negotiation_id) is None:
            return None
        if self.records is None:
            return {"unconfirmed": "this agent keeps no records file"}
        return self.records.proof(negotiation_id) or {"pending": True}

    def forget_negotiations(self) -> JsonView:
        """``DELETE /negotiations``: erase every record, in memory and in the records file."""
        count = len(self.negotiation_manager.records())
        self.negotiation_manager.forget_records()
        return {"deleted": count}

    def negotiations(self) -> JsonView:
        rounds = [] if self.rounds is None else self.rounds.records()
        return {
            "negotiations": [r.to_json(full=False) for r in self.negotiation_manager.records()],
            "rounds": [r.to_json(self.name) for r in rounds],
            "counts": dict(self.negotiation_manager.counts),
            "dropped": self._dropped(_transport_stats(self.transport)),
        }


def _journal_holds(records: AgentRecords, then: Callable[[str, RoundRecord, Hold], None] | None,
                   grant: Callable[[str, int], bytes | None] | None,
                   ) -> Callable[[str, RoundRecord, Hold], None]:
    """An ``on_hold`` that also keeps each hold of a round, with the resource's signed grant,
    in the records file."""

    def hold(name: str, record: RoundRecord, held: Hold) -> None:
        try:
            frame = None if grant is None else grant(record.resource, held.fencing)
            records.round(record.to_json(name), held, frame)
        except Exception:  # the records file must not keep the robot holding
            _log.exception("keeping round %s in the records file failed", record.id)
        if then is not None:
            then(name, record, held)

    return hold


class _BoundService:
    """The Negotiation Manager with the request's strategy and timeout bound."""

    def __init__(self, manager: NegotiationManager, *, strategy: str | None,
                 timeout: float | None) -> None:
        self._manager = manager
        self._strategy = strategy
        self._timeout = timeout

    def negotiate(self, peer: str, *, tasks: Sequence[str] | None = None,
                  arrival: float | None = None,
                  resource: str | None = None) -> NegotiationRecord:
        return self._manager.negotiate(peer, tasks=tasks, arrival=arrival, resource=resource,
                                       strategy=self._strategy, timeout=self._timeout)


def _transport_stats(transport: AgentTransport) -> JsonView:
    """Transport-level drop counters and the peers whose liveliness is seen."""
    return {"dropped": dict(transport.dropped), "peers": sorted(transport.alive_peers())}


# -- experiments: parties as JSON -------------------------------------------------------


def party_to_json(party: Party) -> bytes:
    """A party (graded weights and conditions) as JSON for ``PUT /party``."""
    graded = party.graded
    return json.dumps(
        {
            "weights": dict(graded.weights),
            "tasks": sorted(graded.tasks),
            "profile": graded.profile,
            "context_class": graded.context_class,
            "conditions": [
                {"term": c.term, "order": c.order, "disclosable": c.disclosable,
                 "inferred_by": c.inferred_by}
                for c in party.conditions
            ],
        }
    ).encode()


def check_party(party: Party, domain: ontology.Domain) -> None:
    """``InvalidInputError`` unless ``party`` speaks ``domain``'s vocabulary.

    Every condition and every weighed term must be a status condition of the
    domain, every task one of its tasks, and the conditions' orders positive
    (``Party`` itself refuses a condition listed twice). The context class is
    not checked: a context document may mint its own (RobEthiChor-ROS does).
    Weights are integers (``party_from_json``); their size is not bounded,
    since a weight sums grades over activated dispositions.
    """
    known = set(domain.conditions)
    problems: list[str] = []
    for condition in party.conditions:
        if condition.term not in known:
            problems.append(f"condition {condition.term} is not a status condition of the domain")
        if condition.order < 1:
            problems.append(f"condition {condition.term} has order {condition.order} (< 1)")
    problems += [f"weight for {term}, which is not a status condition of the domain"
                 for term in sorted(set(party.graded.weights) - known)]
    problems += [f"task {task} is not a task of the domain"
                 for task in sorted(set(party.graded.tasks) - set(domain.tasks))]
    if problems:
        shown = "; ".join(problems[:5]) + (f" (and {len(problems) - 5} more)"
                                           if len(problems) > 5 else "")
        raise InvalidInputError(f"the party does not fit this agent's domain: {shown}")


def party_from_json(body: bytes, *, name: str) -> Party:
    try:
        data = json.loads(body)
        weights = {str(k): int(v) for k, v in data["weights"].items()}
        conditions = [
            StatusCondition(term=str(c["term"]), order=int(c["order"]),
                            disclosable=bool(c.get("disclosable", True)),
                            inferred_by=c.get("inferred_by"))
            for c in data["conditions"]
        ]
        graded = GradedSet(weights=weights, tasks=frozenset(data.get("tasks", ())),
                           profile=data.get("profile"), context_class=data.get("context_class"))
    except (ValueError, KeyError, TypeError, AttributeError, OverflowError) as error:
        # OverflowError: int(Infinity), which json.loads reads
        raise InputError(f"not a party document: {error}", source="request body") from None
    return Party(name=name, graded=graded, conditions=conditions)

