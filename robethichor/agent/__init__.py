"""One robot's RobEthiChor: the paper's components, the REST connector and the agent process.

* ``EthicalContextManager`` — monitor and analyze: status, context and
  observations in, inferred-context changes out;
* ``EthicsManager`` — plan and execute: the active profile and the graded set
  handed to the Negotiation Manager (a ``PartyExecutor``) at each change;
* ``NegotiationManager`` — the negotiation service over the Zenoh transport,
  with redacted records (``NegotiationRecord``);
* ``MissionController`` (protocol), ``ScenarioController`` (the paper's
  elevator and corridor), ``resolve_contention``;
* ``Agent`` — the components wired, and the operations the connector exposes;
  ``party_to_json``/``party_from_json`` (the one party codec) and
  ``check_party`` (``PUT /party`` checks a party against the agent's domain);
* ``create_app`` — the FastAPI connector (``Mount``: a hook adding routes, such
  as RobEthiApp's, which the CLI injects); ``AgentConfig``, ``run_agent``,
  ``parse_http`` — the process behind ``robethichor agent``;
* ``AgentProcess``, ``spawn_pair``, ``load_persona`` — the client of
  ``robethichor agent`` processes on loopback, for the CLI's demos and its
  ``experiment ... --transport zenoh`` (``cli/_demo``, ``cli/_pair_runner``),
  the app's demo and the tests;
* ``ResourceRounds`` — the robot's side of k-party rounds at a resource (its
  requests, pairwise negotiations, signed concessions, grants and holds;
  ``RoundRecord``, ``RoundState``, ``Hold``), over a ``StatementLink``
  (``ZenohStatementLink``: signed statements on the agent's own Zenoh session);
* ``AgentHost`` — several agents in one process (``robethichor fleet``, and
  ``robethichor demo --robots K``, ``cli/_demo_robots``).
"""

from ._agent import (
    Agent,
    AgentTransport,
    DocumentKind,
    MediaType,
    check_party,
    party_from_json,
    party_to_json,
)
from ._connector import DEFAULT_MAX_BODY, Mount, create_app
from ._context_manager import (
    ChangeKind,
    ContextChange,
    ContextListener,
    EthicalContextManager,
    InferredContext,
    SensorSource,
)
from ._ethics_manager import ActiveState, EthicsManager, PartyExecutor, infer_context
from ._grant_link import ZenohStatementLink
from ._host import AgentHost, FleetSpec, HostedRobot, Visit, load_fleet_spec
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
from ._negotiation_manager import (
    NegotiationManager,
    NegotiationRecord,
    NegotiationTransport,
    NotReady,
)
from ._pair import (
    PROGRAM,
    AgentProcess,
    free_port,
    interrupts_deferred,
    load_persona,
    spawn_pair,
    throwaway_identities,
    wait_peers,
)
from ._process import AgentConfig, Announce, parse_http, run_agent
from ._round_records import Hold, RoundRecord, RoundState, StatementLink
from ._rounds import ResourceRounds

__all__ = [
    "FleetSpec",
    "load_fleet_spec",
    "ZenohStatementLink",
    "AgentHost",
    "HostedRobot",
    "Visit",
    "Hold",
    "ResourceRounds",
    "RoundRecord",
    "RoundState",
    "StatementLink",
    "DEFAULT_MAX_BODY",
    "PROGRAM",
    "Action",
    "ActiveState",
    "Agent",
    "AgentConfig",
    "AgentProcess",
    "AgentTransport",
    "Announce",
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
    "Mount",
    "NegotiationManager",
    "NegotiationRecord",
    "NegotiationService",
    "NegotiationTransport",
    "NotReady",
    "PartyExecutor",
    "ScenarioController",
    "SensorSource",
    "check_party",
    "create_app",
    "free_port",
    "infer_context",
    "parse_http",
    "party_from_json",
    "party_to_json",
    "resolve_contention",
    "run_agent",
    "load_persona",
    "interrupts_deferred",
    "throwaway_identities",
    "spawn_pair",
    "wait_peers",
]
