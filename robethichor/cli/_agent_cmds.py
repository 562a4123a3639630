"""``robethichor agent`` (one robot's RobEthiChor process) and ``robethichor demo``.

``agent`` serves the REST connector and negotiates over Zenoh until
interrupted; it prints one JSON readiness line on stdout. Exit codes: 0 after
a clean stop (SIGINT/SIGTERM), 2 for bad options or an unreadable token file,
identity, trust folder or domain (or neither ``--identity``/``--trust`` nor
``--insecure``), 3 when the HTTP port or the Zenoh endpoint cannot be opened.

``agent --ros-compat`` (optional, unauthenticated) negotiates instead with
unmodified RobEthiChor-ROS robots, in their protocol on ``/negotiation_msgs``,
joined through their Zenoh router with the options ``ros-bridge`` has
(``--router``, ``--namespace``, ``--domain-id``, ``--ros-distro``, defined once
in ``_ros_cmds``). It warns at start, and is mutually exclusive with
``--identity``/``--trust``/``--insecure`` and ``--connect`` (docs/ros.md).

``demo`` makes two throwaway identities, starts two agents on loopback,
configures them over HTTP with the bundled Alice and Bob and plays the
airport (elevator) and hospital (corridor) scenarios over Zenoh. Exit codes:
0 when both scenarios ran and the two robots never both proceeded, 3 otherwise.
``demo --robots K`` runs K agents in this process and one ``lift`` resource's
controller behind a router on loopback (``_demo_robots``): exit 0
when every robot was served once, one at a time, 3 otherwise.
"""

from __future__ import annotations

import logging
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from robethichor._errors import InputError

from ._options import DomainIdOption, NamespaceOption, RosDistroOption, RouterOption
from ._ros_cmds import bridge_config

if TYPE_CHECKING:
    from robethichor.agent import AgentConfig
    from robethichor.ontology import Domain
    from robethichor.ros import BridgeConfig, RosCompatTransport

    #: How ``run_agent`` opens the transport of ``--ros-compat`` instead of the Zenoh one.
    OpenTransport = Callable[[AgentConfig, Domain], RosCompatTransport]

__all__ = ["register"]

# -- the options of ``agent`` (the ROS ones are shared with ``ros-bridge``: ``_options``) --

_Name = Annotated[str, typer.Option("--name", help="this agent's name on the network "
                                    "([A-Za-z0-9_.-], at most 64 characters)")]
_Http = Annotated[str, typer.Option("--http", help="HOST:PORT of the REST connector "
                                    "(port 0: any free port)")]
_Listen = Annotated[list[str] | None, typer.Option(
    "--listen", help="Zenoh endpoint to listen on, e.g. tcp/127.0.0.1:7447 (repeatable)")]
_Connect = Annotated[list[str] | None, typer.Option(
    "--connect", help="Zenoh endpoint of a peer to connect to (repeatable)")]
_TokenFile = Annotated[Path | None, typer.Option(
    "--token-file", help="file holding the bearer token; without it a random token is "
    "written to a new private file whose path the readiness line shows, removed when "
    "the agent exits")]
_Domain = Annotated[list[Path] | None, typer.Option(
    "--domain", help="domain ontology or the paper's JSON domain files (repeatable; "
    "default: the bundled core, paper, airport and hospital ontologies)")]
_Rules = Annotated[list[Path] | None, typer.Option(
    "--rules", metavar="DIR", help="a folder of the domain's own rules (.rq files; "
    "repeatable), run with the bundled ones and those the domain declares")]
_Shapes = Annotated[list[Path] | None, typer.Option(
    "--shapes", metavar="FILE", help="a SHACL shapes file added to the bundled shapes "
    "(repeatable): every upload is validated with both")]
_Mapping = Annotated[list[Path] | None, typer.Option(
    "--mapping", metavar="FILE", help="a mapping set (SSSOM TSV, or Turtle with OWL/SKOS "
    "mapping axioms; repeatable) this robot reads a peer's terms and tasks of other "
    "vocabularies with (docs/interop.md)")]
_RequireActive = Annotated[bool, typer.Option(
    "--require-active-profile", help="refuse (422) an upload that leaves no active "
    "context profile; by default it is accepted with a warning (every weight 0)")]
_Timeout = Annotated[float, typer.Option(
    "--timeout", min=0.1, max=600, help="bound of one negotiation, seconds")]
_Strategy = Annotated[str, typer.Option(
    "--strategy", help="declared, minimal, maximal, batch:K or deadline:R")]
_MaxBody = Annotated[int, typer.Option(
    "--max-body", min=1024, help="largest accepted request body, bytes")]
_Experiments = Annotated[bool, typer.Option(
    "--experiments", help="accept PUT /party (precomputed parties, for "
    "experiment ... --transport zenoh), each checked against the domain")]
_ZenohConfig = Annotated[Path | None, typer.Option(
    "--zenoh-config", help="a JSON object of extra Zenoh configuration paths to "
    "values, e.g. for TLS or user/password authentication (docs/zenoh-security.md)")]
_LogLevel = Annotated[str, typer.Option("--log-level", help="debug, info, warning or error")]
_Identity = Annotated[Path | None, typer.Option(
    "--identity", metavar="FILE", help="this robot's private key (from `robethichor "
    "identity new`); every negotiation is authenticated with it")]
_Trust = Annotated[Path | None, typer.Option(
    "--trust", metavar="DIR", help="folder of the public keys (NAME.pub) of the robots "
    "this one negotiates with; a robot not in it is never answered")]
_Insecure = Annotated[bool, typer.Option(
    "--insecure", help="run without identity: sessions are not authenticated and "
    "anyone on the network can speak in any robot's name (a warning is printed and "
    "/health shows \"authenticated\": false)")]
_RosCompat = Annotated[bool, typer.Option(
    "--ros-compat", help="negotiate with unmodified RobEthiChor-ROS robots in their own "
    "unauthenticated protocol on /negotiation_msgs, through their Zenoh router "
    "(--router; --listen then defaults to none); a winner proceeds although the peer is "
    "not authenticated (a warning is printed; docs/ros.md)")]
_Records = Annotated[Path | None, typer.Option(
    "--records", metavar="FILE", help="the SQLite file of this robot's negotiation "
    "records, hash-chained and signed, kept across restarts (mode 0600; default: "
    "NAME.records.sqlite beside --identity; without an identity, memory only; "
    "check it with `robethichor audit verify`)")]
_KeepRecords = Annotated[float | None, typer.Option(
    "--keep-records", metavar="DAYS", min=0.001, help="delete records "
    "older than DAYS from the old end, leaving a signed checkpoint (default: keep "
    "all)")]

_DEFAULT_NAMESPACE = "/robethichor"
_DEFAULT_DISTRO = "humble"


def register(app: typer.Typer) -> None:
    """Add ``agent`` and ``demo`` to ``app``."""
    app.command("agent")(agent_command)
    app.command("demo")(demo_command)


def agent_command(
    name: _Name,
    http: _Http = "127.0.0.1:8000",
    listen: _Listen = None,
    connect: _Connect = None,
    token_file: _TokenFile = None,
    domain: _Domain = None,
    rules: _Rules = None,
    shapes: _Shapes = None,
    mapping: _Mapping = None,
    require_active_profile: _RequireActive = False,
    timeout: _Timeout = 10.0,
    strategy: _Strategy = "declared",
    max_body: _MaxBody = 1024 * 1024,
    experiments: _Experiments = False,
    zenoh_config: _ZenohConfig = None,
    log_level: _LogLevel = "info",
    identity: _Identity = None,
    trust: _Trust = None,
    insecure: _Insecure = False,
    ros_compat: _RosCompat = False,
    router: RouterOption = None,
    namespace: NamespaceOption = _DEFAULT_NAMESPACE,
    domain_id: DomainIdOption = None,
    ros_distro: RosDistroOption = _DEFAULT_DISTRO,
    records: _Records = None,
    keep_records: _KeepRecords = None,
) -> None:
    """Run one robot's RobEthiChor agent: REST connector + negotiation over Zenoh."""
    # Imported here: ``robethichor --help`` need not load the agent, the app or Zenoh.
    from robethichor.agent import AgentConfig, parse_http, run_agent
    from robethichor.app import announce_pairing, include_app
    from robethichor.transport import valid_name

    if not valid_name(name):
        raise InputError(f"--name must match [A-Za-z0-9_.-]{{1,64}}, got {name!r}", term=name)
    if log_level.lower() not in {"debug", "info", "warning", "error"}:
        raise InputError(f"--log-level: unknown level {log_level!r}", term=log_level)
    host, port = parse_http(http)
    open_transport: OpenTransport | None = None
    if ros_compat:
        if connect:
            raise InputError("--ros-compat joins the ROS graph through --router, not --connect")
        bridge = bridge_config(router=router, namespace=namespace, domain_id=domain_id,
                               ros_distro=ros_distro, node_name="robethichor_negotiation",
                               listen=listen, zenoh_config=zenoh_config)
        endpoints, connect = tuple(bridge.listen), list(bridge.router)
        open_transport = _ros_transport(bridge)
    elif router or domain_id is not None or namespace != _DEFAULT_NAMESPACE \
            or ros_distro != _DEFAULT_DISTRO:
        raise InputError("--router, --namespace, --domain-id and --ros-distro go with "
                         "--ros-compat")
    else:
        endpoints = tuple(listen or ("tcp/127.0.0.1:7447",))
    config = AgentConfig(
        name=name, http_host=host, http_port=port, listen=endpoints,
        connect=tuple(connect or ()), token_file=token_file, domain=tuple(domain or ()),
        rules=tuple(rules or ()), shapes=tuple(shapes or ()), mappings=tuple(mapping or ()),
        require_active_profile=require_active_profile, timeout=timeout, strategy=strategy,
        max_body=max_body, experiments=experiments, zenoh_config=zenoh_config,
        log_level=log_level.lower(), identity=identity, trust=trust, insecure=insecure,
        ros_compat=ros_compat, records=records, keep_records=keep_records)
    # The process's logging is configured here, at its entry point, never in the library.
    logging.basicConfig(level=log_level.upper(), stream=sys.stderr,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    # RobEthiApp rides on the connector: /app, GET /pairing, and a pairing QR code at start.
    code = run_agent(config, mounts=[include_app], announce=announce_pairing,
                     open_transport=open_transport)
    if code:
        raise typer.Exit(code)


def _ros_transport(bridge: BridgeConfig) -> OpenTransport:
    """How ``run_agent`` opens the transport of ``--ros-compat``: the ROS robots' protocol."""

    def open_transport(config: AgentConfig, loaded: Domain) -> RosCompatTransport:
        from robethichor.ros import RosCompatTransport

        return RosCompatTransport(bridge, name=config.name, domain=loaded).open()

    return open_transport


def demo_command(
    timeout: Annotated[float, typer.Option(
        "--timeout", min=1, max=600, help="bound of the whole demo, seconds")] = 90.0,
    json_output: Annotated[bool, typer.Option("--json", help="one JSON object on stdout")] = False,
    app: Annotated[bool, typer.Option(
        "--app", help="start both robots with their apps, print two pairing URLs and serve "
        "until Ctrl-C (a person plays Alice and Bob in two browsers)")] = False,
    robots: Annotated[int | None, typer.Option(
        "--robots", metavar="K", help="K robots (2 to 10: personas A, B, C, ...) and one "
        "lift resource on loopback, all arriving together in alphabetical order: print "
        "the order with a reason per place and who held the lift when")] = None,
) -> None:
    """Two robots, Alice's and Bob's, negotiate the airport elevator and the hospital corridor."""
    from ._demo import run_demo

    if robots is not None:
        if app:
            raise InputError("--robots and --app are two different demos: give one",
                             term="--robots")
        from ._demo_robots import run_robots_demo
        from ._fleet_cmds import loopback_site

        code = run_robots_demo(robots, infrastructure=loopback_site, timeout=timeout,
                               json_output=json_output)
        if code:
            raise typer.Exit(code)
        return
    if app:
        from robethichor.app import run_app_demo

        raise typer.Exit(run_app_demo())
    code = run_demo(timeout=timeout, json_output=json_output)
    if code:
        raise typer.Exit(code)
