"""The connector's request and response bodies, as pydantic models.

They are the OpenAPI document's schemas (``GET /openapi.json``), so a client
generated from it knows every answer, errors included. The ``Agent``'s views
(``context_json``, ``active_json``, ``NegotiationRecord.to_json``...) produce
plain JSON; the routes declare these models as their ``response_model``, and
FastAPI checks each answer against them, so the document and the answers
cannot drift apart.
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, Field, model_validator

from robethichor.ontology import ValidationReport

__all__ = [
    "ActiveAnswer",
    "ActiveView",
    "ContextView",
    "ErrorBody",
    "GoalAnswer",
    "GoalRequest",
    "Health",
    "InputErrorBody",
    "InvalidBody",
    "NegotiationList",
    "NegotiationRequest",
    "NegotiationSummary",
    "NegotiationView",
    "OntologyVersion",
    "PartyInstalled",
    "ProofView",
    "RecordsDeleted",
    "PlaceView",
    "PlannedTask",
    "HoldView",
    "RosterEntry",
    "RoundPair",
    "RoundView",
    "PublicHealth",
    "ShaclReport",
    "ShaclViolation",
    "UploadAnswer",
]

# -- requests ------------------------------------------------------------------------------


class GoalRequest(BaseModel):
    goal: str = Field(description="the goal's name, e.g. reach-gate or reach-ward")
    parameters: dict[str, str] = Field(default_factory=dict)


class NegotiationRequest(BaseModel):
    """A bilateral negotiation with ``peer``; or, with a ``resource`` and no peer, joining
    that resource's k-party round (the resource fixes the roster and grants it)."""

    peer: str | None = Field(default=None, description="the other robot's agent name; "
                             "none: join the resource's round")
    tasks: list[str] | None = Field(
        default=None, description="contended task IRIs; default: the mission's or the domain's"
    )
    task: str | None = Field(default=None, description="one contended task (added to tasks)")
    resource: str | None = Field(default=None, description="the contended resource, e.g. elevator")
    strategy: str | None = Field(default=None, description="declared, minimal, maximal, batch:K")
    arrival: float | None = Field(
        default=None, allow_inf_nan=False,
        description="when this robot reached the resource (epoch seconds)")
    timeout: float | None = Field(default=None, gt=0, le=600, allow_inf_nan=False,
                                  description="bound of this negotiation, seconds (a round: "
                                  "until the order is known, default 30)")
    use_for: float | None = Field(default=None, gt=0, le=3600, allow_inf_nan=False,
                                  description="a round only: release the resource this many "
                                  "seconds after the grant (default: hold until released "
                                  "or the lease ends)")

    @model_validator(mode="after")
    def _names_a_counterpart(self) -> NegotiationRequest:
        # A body with neither is malformed whatever the agent's state: a 422 like any
        # other schema error, raised before the request reaches the Mission Controller.
        if self.peer is None and self.resource is None:
            raise ValueError("give a peer (a bilateral negotiation) or a resource (join "
                             "its round)")
        return self


# -- views ---------------------------------------------------------------------------------


class ContextView(BaseModel):
    """``GET /context``: what the Ethical Context Manager infers, and from what."""

    classes: list[str] = Field(description="context classes (IRIs) the context belongs to")
    attributes: dict[str, str] = Field(description="context attribute IRIs to values")
    inferences: list[str] = Field(description="what the rules inferred, with the rule's name")
    version: int
    has: dict[str, bool] = Field(description="which of status, context, observations are set")
    unchanged_observations: int = Field(
        description="observation uploads that changed nothing (not re-planned)")


class ActiveView(BaseModel):
    """The executed state: the active context profile and the party negotiated with."""

    profile: str | None
    context_profile: str | None
    context_class: str | None
    reason: str | None
    tasks: list[str]
    conditions: int
    version: int
    warnings: list[str]


class ActiveAnswer(BaseModel):
    """``GET /profile/active``: the executed state, or what is missing for one."""

    active: ActiveView | None
    missing: list[str] = Field(description="profile, status, context: what is still needed")


class UploadAnswer(BaseModel):
    """An accepted upload: what it was, and the context and active profile after it."""

    accepted: str
    context: ContextView
    active: ActiveAnswer
    warnings: list[str] = Field(
        default_factory=list,
        description="every warning of the uploaded document, the domain and the executed "
        "state (no active profile, a grade naming an unknown disposition, a disposition a "
        "task lists twice, ...): accepted, but worth reading")


class PlannedTask(BaseModel):
    name: str
    resource: str | None
    ethical_tasks: list[str]
    alternative: str | None


class GoalAnswer(BaseModel):
    """``POST /goal``: the Mission Controller's plan."""

    goal: str
    tasks: list[PlannedTask]


class NegotiationSummary(BaseModel):
    """One stored negotiation (redacted; ``GET /negotiations`` lists these)."""

    id: str
    peer: str
    role: str
    outcome: str | None = Field(description="winner, loser, no-agreement, or none")
    decision: str = Field(description="proceed or wait")
    fallback: bool = Field(description="the decision is first-come-first-served's")
    reason: str
    rounds: int
    starter: str | None
    first_come: str | None
    tasks: list[str]
    strategy: str
    seconds: float
    recorded_at: float
    resource: str | None
    action: str | None
    explanation: str
    dropped: dict[str, int]
    refusal: str | None
    authenticated: bool
    protocol: str
    warnings: list[str] = Field(
        default_factory=list,
        description="the warnings of the state this robot negotiated with (see UploadAnswer)")
    translations: list[dict[str, Any]] = Field(
        default_factory=list, description="how this robot read the contended tasks of "
        "another vocabulary: {offered, understood_as, via, source, kind} (docs/interop.md)")
    ontologies: list[OntologyVersion] = Field(
        default_factory=list, description="the ontologies this robot spoke in it")
    peer_ontologies: list[OntologyVersion] = Field(
        default_factory=list, description="the ontologies the peer named in its signed "
        "handshake (empty when it named none)")


class NegotiationView(NegotiationSummary):
    """One negotiation with this robot's own transcript (never the peer's conditions)."""

    transcript: list[dict[str, Any]]


class RosterEntry(BaseModel):
    name: str
    arrival: float = Field(description="seconds after the round's first request, on the "
                           "resource's clock")


class PlaceView(BaseModel):
    """One place of a round's order and why (outcome bits only, no condition)."""

    position: int
    name: str
    reason: str


class HoldView(BaseModel):
    """One interval this robot used the resource (``start``/``end``: the monotonic clock)."""

    fencing: int
    start: float
    end: float | None
    start_wall: float
    end_wall: float | None
    stop_by: float = Field(description="the latest moment it stops: the lease's end minus "
                           "the margin, or use_for")
    ended: str | None = Field(description="released, used, lease or closed; none while held")


class RoundPair(BaseModel):
    """One pairwise negotiation of the round (this robot's record of it, redacted)."""

    peer: str
    id: str
    outcome: str | None
    reason: str
    rounds: int
    starter: str | None
    explanation: str


class RoundView(BaseModel):
    """This robot's k-party round at a resource: the order, its place, and whether it holds."""

    id: str
    kind: str = Field(description="round")
    resource: str
    round: str | None = Field(description="the resource's round id, once its roster came")
    state: str = Field(description="requested, negotiating, waiting, holding, done or left")
    tasks: list[str]
    requested_at: float
    ordered_at: float | None
    roster: list[RosterEntry]
    order: list[str] = Field(description="the robots' names, first to last")
    place: int | None = Field(description="this robot's place in the order, from 1")
    places: list[PlaceView]
    holding: bool = Field(description="whether this robot holds the resource now")
    fencing: int | None = Field(description="the fencing number of its latest grant")
    holds: list[HoldView]
    pairs: list[RoundPair]
    error: str | None
    timing: dict[str, float | None] = Field(
        default_factory=dict, description="requested, roster and ordered: when this robot "
        "asked, got the roster and got the order (the machine's monotonic clock, seconds)")


class NegotiationList(BaseModel):
    negotiations: list[NegotiationSummary]
    rounds: list[RoundView] = Field(default_factory=list)
    counts: dict[str, int]
    dropped: dict[str, int]


class OntologyVersion(BaseModel):
    """One ontology a robot speaks and its ``owl:versionIRI`` (``None``: it declares none)."""

    ontology: str
    version: str | None = None


class PublicHealth(BaseModel):
    """``GET /health`` without the token: alive, nothing else."""

    status: str


class Health(PublicHealth):
    """``GET /health`` with the token."""

    name: str
    authenticated: bool
    protocol: str
    ready: bool
    uptime: float
    negotiations: dict[str, int]
    dropped: dict[str, int]
    peers: list[str]
    holding: list[str] = Field(default_factory=list,
                               description="the resources this robot holds now")
    ontologies: list[OntologyVersion] = Field(
        default_factory=list, description="the ontologies this robot speaks, with their "
        "versions, as its signed handshakes name them (docs/interop.md)")


class ProofView(BaseModel):
    """``GET /negotiations/{id}/proof``: the outcome statement both robots signed.

    ``statement`` and ``signatures`` (robot -> hex Ed25519 signature over
    ``robethichor-outcome-v1`` + the statement's canonical JSON) once both
    signed; ``pending`` before the peer's signature arrived; ``unconfirmed``
    with the reason when it never will (docs/audit.md).
    """

    statement: dict[str, Any] | None = None
    signatures: dict[str, str] | None = None
    pending: bool | None = None
    unconfirmed: str | None = None


class RecordsDeleted(BaseModel):
    """``DELETE /negotiations``: every record erased (memory, records file, its WAL)."""

    deleted: int


class PartyInstalled(BaseModel):
    installed: bool
    conditions: int


# -- errors --------------------------------------------------------------------------------


class ShaclViolation(BaseModel):
    """One SHACL result (``robethichor.ontology.Violation``)."""

    focus: str
    path: str | None
    value: str | None
    constraint: str
    message: str
    shape: str | None
    severity: str


class ShaclReport(BaseModel):
    """A SHACL validation report (``robethichor.ontology.ValidationReport``)."""

    conforms: bool
    violations: list[ShaclViolation]

    @classmethod
    def of(cls, report: ValidationReport) -> ShaclReport:
        return cls.model_validate(report.as_json())


class ErrorBody(BaseModel):
    """Every error's body: what went wrong (``detail`` repeats it for FastAPI clients)."""

    error: str
    detail: str | None = None


class InputErrorBody(ErrorBody):
    """400 (or 422 for a document that names another one to load): where the input is bad."""

    source: str | None
    line: int | None
    term: str | None


class InvalidBody(ErrorBody):
    """422: the document was read but does not conform; the SHACL report when there is one."""

    report: ShaclReport | None
