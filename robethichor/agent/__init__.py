"""One robot's RobEthiChor: the paper's components, the REST connector and the agent process.

* ``EthicalContextManager`` — monitor and analyze: status, context and
  observations in, inferred-context changes out;
* ``EthicsManager`` — plan and execute: the active profile and the graded set
  handed to the Negotiation Manager at each change;
* ``NegotiationManager`` — the negotiation service over the Zenoh transport,
  with redacted records (``NegotiationRecord``);
* ``MissionController`` (protocol), ``ScenarioController`` (the paper's
  elevator and corridor), ``resolve_contention``;
* ``create_app`` — the FastAPI connector; ``Agent``, ``AgentConfig``,
  ``run_agent`` — the process behind ``robethichor agent``;
* ``AgentProcess``, ``spawn_pair``, ``pair_runner`` — agents as subprocesses on
  loopback, for the demo, the tests and ``experiment ... --transport zenoh``;
* ``run_demo`` — ``robethichor demo``.
"""

from ._connector import DEFAULT_MAX_BODY, DocumentKind, MediaType, create_app
from ._context_manager import (
    ChangeKind,
    ContextChange,
    ContextListener,
    EthicalContextManager,
    InferredContext,
    SensorSource,
)
from ._demo import run_demo
from ._ethics_manager import ActiveState, EthicsManager, infer_context
from ._mission_controller import (
    Action,
    Contention,
    Decision,
    Goal,
    MissionController,
    MissionTask,
    NegotiationService,
    ScenarioController,
    resolve_contention,
)
from ._negotiation_manager import NegotiationManager, NegotiationRecord, NotReady, slow_party
from ._pair import AgentProcess, PairRunner, free_port, pair_runner, spawn_pair
from ._process import Agent, AgentConfig, party_from_json, party_to_json, run_agent

__all__ = [
    "DEFAULT_MAX_BODY",
    "Action",
    "ActiveState",
    "Agent",
    "AgentConfig",
    "AgentProcess",
    "ChangeKind",
    "Contention",
    "ContextChange",
    "ContextListener",
    "Decision",
    "DocumentKind",
    "EthicalContextManager",
    "EthicsManager",
    "Goal",
    "InferredContext",
    "MediaType",
    "MissionController",
    "MissionTask",
    "NegotiationManager",
    "NegotiationRecord",
    "NegotiationService",
    "NotReady",
    "PairRunner",
    "ScenarioController",
    "SensorSource",
    "create_app",
    "free_port",
    "infer_context",
    "pair_runner",
    "party_from_json",
    "party_to_json",
    "resolve_contention",
    "run_agent",
    "run_demo",
    "slow_party",
    "spawn_pair",
]
