"""The Mission Controller: goal -> tasks, and what to do when a task needs a contended resource.

The paper leaves the robot's own controller in charge of its mission
("Goal-Task-Action"); RobEthiChor only asks it two things: which tasks a goal
expands to, and, when a task needs a resource another robot also wants, to call
the negotiation service and continue according to the outcome (proceed, wait,
or replan an alternative). ``MissionController`` is that contract as a
``typing.Protocol`` so any controller (a ROS node bridge, a simulator, a
test double) can plug in without inheriting from anything here.

``ScenarioController`` is the demo controller: it plays the paper's two
scenarios, the elevator at the airport and the narrow corridor at the
hospital, from small built-in mission specifications.
"""

from __future__ import annotations

import threading
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Protocol, TypeVar, runtime_checkable

from robethichor._errors import InputError
from robethichor.negotiation import Decision

__all__ = [
    "Action",
    "Contention",
    "Decision",
    "Goal",
    "MissionController",
    "MissionTask",
    "NegotiationService",
    "ScenarioController",
    "SCENARIO_GOALS",
    "resolve_contention",
]


class Action(StrEnum):
    """What the Mission Controller does next with its mission."""

    PROCEED = "proceed"
    WAIT = "wait"
    REPLAN = "replan"


@dataclass(frozen=True, slots=True)
class MissionTask:
    """One step of a mission; ``resource`` names the shared resource it needs, if any.

    ``ethical_tasks`` are the ontology task IRIs whose ethical implications a
    negotiation over this step is about; empty means the domain's default
    contended tasks. ``alternative`` names a step that avoids the resource
    (another path), which a loser can replan to instead of waiting.
    """

    name: str
    resource: str | None = None
    ethical_tasks: tuple[str, ...] = ()
    alternative: str | None = None


@dataclass(frozen=True, slots=True)
class Goal:
    """A goal the user selected (through the companion app, ``POST /goal``)."""

    name: str
    parameters: Mapping[str, str] = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class Contention:
    """A contended resource detected while executing the mission.

    ``arrival`` is when this robot reached the resource (seconds since the
    epoch): the first-come-first-served fallback compares the two robots'
    arrival times when the negotiation ends without agreement or fails.
    """

    peer: str
    resource: str | None = None
    tasks: tuple[str, ...] | None = None
    arrival: float | None = None


class NegotiationReport(Protocol):
    """What the Mission Controller reads of a negotiation's report (a ``NegotiationRecord``)."""

    @property
    def decision(self) -> Decision: ...


_Report = TypeVar("_Report", bound=NegotiationReport)
_Report_co = TypeVar("_Report_co", bound=NegotiationReport, covariant=True)


class NegotiationService(Protocol[_Report_co]):
    """What the Negotiation Manager offers the Mission Controller (the NegotiationService)."""

    def negotiate(
        self,
        peer: str,
        *,
        tasks: Sequence[str] | None = None,
        arrival: float | None = None,
        resource: str | None = None,
    ) -> _Report_co:
        """Negotiate with ``peer`` over ``tasks``; the report has a ``decision``."""
        ...


@runtime_checkable
class MissionController(Protocol):
    """The contract between a robot's own controller and RobEthiChor."""

    def plan(self, goal: Goal) -> Sequence[MissionTask]:
        """Expand ``goal`` into the tasks of a mission (pre-defined specs or a planner)."""
        ...

    def ethical_tasks(self, contention: Contention) -> tuple[str, ...] | None:
        """The ontology tasks a negotiation over ``contention`` is about (None: defaults)."""
        ...

    def arrival(self, peer: str) -> float | None:
        """When this robot reached the resource it contends with ``peer`` (None: unknown)."""
        ...

    def contention_with(self, peer: str) -> Contention:
        """The contention ``peer`` asks us to negotiate, as this controller sees it."""
        ...

    def on_outcome(self, decision: Decision, *, resource: str | None = None) -> Action:
        """Continue the mission after a negotiation: proceed, wait, or replan."""
        ...


# The paper's two scenarios as mission specifications. The ethical task is the
# replication's single task (paper:t1), which both scenario profiles grade.
_PAPER_TASK = "https://w3id.org/robethichor/paper#t1"

SCENARIO_GOALS: Mapping[str, tuple[MissionTask, ...]] = {
    # Airport: bring the passenger to the gate; the elevator takes one wheelchair.
    "reach-gate": (
        MissionTask("move-to-elevator"),
        MissionTask("use-elevator", resource="elevator", ethical_tasks=(_PAPER_TASK,)),
        MissionTask("move-to-gate"),
    ),
    # Hospital: bring the patient to the ward; the corridor is too narrow for two.
    "reach-ward": (
        MissionTask("move-to-corridor"),
        MissionTask(
            "traverse-corridor",
            resource="corridor",
            ethical_tasks=(_PAPER_TASK,),
            alternative="take-service-corridor",
        ),
        MissionTask("move-to-ward"),
    ),
}


class ScenarioController:
    """The demo controller: plays the paper's elevator and corridor scenarios.

    A loser waits for the resource unless its current step has an
    alternative, in which case it replans (the hospital corridor: Bob "either
    waits for Alice to pass through it or finds another path"). Thread-safe,
    because the connector and the responder side of the transport both call it.
    """

    def __init__(self, *, goals: Mapping[str, Sequence[MissionTask]] | None = None) -> None:
        self._goals = {name: tuple(tasks) for name, tasks in (goals or SCENARIO_GOALS).items()}
        self._lock = threading.Lock()
        self._goal: Goal | None = None
        self._tasks: tuple[MissionTask, ...] = ()

    @property
    def goal(self) -> Goal | None:
        return self._goal

    @property
    def tasks(self) -> tuple[MissionTask, ...]:
        return self._tasks

    def plan(self, goal: Goal) -> Sequence[MissionTask]:
        try:
            tasks = self._goals[goal.name]
        except KeyError:
            known = ", ".join(sorted(self._goals))
            raise InputError(
                f"unknown goal {goal.name!r} (known: {known})", term=goal.name
            ) from None
        with self._lock:
            self._goal = goal
            self._tasks = tasks
        return tasks

    def _task_for(self, resource: str | None) -> MissionTask | None:
        for task in self._tasks:
            if task.resource is not None and (resource is None or task.resource == resource):
                return task
        return None

    def ethical_tasks(self, contention: Contention) -> tuple[str, ...] | None:
        if contention.tasks:
            return contention.tasks
        task = self._task_for(contention.resource)
        if task is not None and task.ethical_tasks:
            return task.ethical_tasks
        return None

    def arrival(self, peer: str) -> float | None:
        """None: the scenarios keep no arrival clock of their own.

        The arrival a request carries (``Contention.arrival``, from ``POST
        /negotiations``) is used instead, else the negotiation service's own
        time; a controller that tracks its robot's position returns it here.
        """
        return None

    def contention_with(self, peer: str) -> Contention:
        task = self._task_for(None)
        return Contention(
            peer=peer,
            resource=None if task is None else task.resource,
            tasks=None if task is None or not task.ethical_tasks else task.ethical_tasks,
            arrival=self.arrival(peer),
        )

    def on_outcome(self, decision: Decision, *, resource: str | None = None) -> Action:
        if decision is Decision.PROCEED:
            return Action.PROCEED
        task = self._task_for(resource)
        if task is not None and task.alternative is not None:
            return Action.REPLAN
        return Action.WAIT


def resolve_contention(
    controller: MissionController,
    service: NegotiationService[_Report],
    contention: Contention,
) -> tuple[Action, _Report]:
    """The Mission Controller's reaction to a detected contention.

    Asks the controller which tasks are involved and when the robot arrived,
    calls the negotiation service, and lets the controller decide how the
    mission continues. Returns the action and the service's report.
    """
    tasks = controller.ethical_tasks(contention)
    arrival = contention.arrival if contention.arrival is not None else controller.arrival(
        contention.peer
    )
    report = service.negotiate(
        contention.peer, tasks=tasks, arrival=arrival, resource=contention.resource
    )
    action = controller.on_outcome(Decision(str(report.decision)), resource=contention.resource)
    return action, report
