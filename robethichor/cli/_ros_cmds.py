"""``robethichor ros-bridge``: the reasoner in a RobEthiChor-ROS robot's ROS 2 graph.

Joins the graph through the robot's Zenoh router as one node that takes the
place of the Ethical Context Manager and the Ethics Manager (docs/ros.md),
prints one JSON readiness line on stdout and runs until SIGINT or SIGTERM.
Exit codes: 0 after a clean stop, 2 for bad options or an unreadable domain,
1 for a domain that does not conform, 3 when the Zenoh session cannot be opened.
"""

from __future__ import annotations

import json
import logging
import os
import signal
import threading
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from robethichor._errors import InputError

from ._options import DomainIdOption, NamespaceOption, RosDistroOption, RouterOption

if TYPE_CHECKING:
    from robethichor.ros import BridgeConfig

__all__ = ["bridge_config", "register"]


def register(app: typer.Typer) -> None:
    """Add ``ros-bridge`` to ``app``."""
    app.command("ros-bridge")(ros_bridge_command)


def _domain_id(value: int | None) -> int:
    if value is not None:
        return value
    text = os.environ.get("ROS_DOMAIN_ID", "").strip()
    if not text:
        return 0
    try:
        return int(text)
    except ValueError:
        raise InputError(f"ROS_DOMAIN_ID is {text!r}; expected a number", term=text) from None


def bridge_config(*, router: list[str] | None, namespace: str, domain_id: int | None,
                  ros_distro: str, node_name: str, listen: list[str] | None,
                  zenoh_config: Path | None) -> BridgeConfig:
    """The ``BridgeConfig`` of the shared options, checked (``InputError`` when bad)."""
    from robethichor.ros import BridgeConfig, RosDistro
    from robethichor.transport import zenoh_options_file

    if not router:
        raise InputError("--router is required: the Zenoh endpoint of the robot's router")
    if ros_distro not in {d.value for d in RosDistro}:
        raise InputError(f"--ros-distro must be humble or jazzy, got {ros_distro!r}",
                         term=ros_distro)
    return BridgeConfig(
        router=tuple(router), namespace=namespace, node_name=node_name,
        domain_id=_domain_id(domain_id), distro=RosDistro(ros_distro),
        listen=tuple(listen or ()), zenoh_options=zenoh_options_file(zenoh_config),
    )


def ros_bridge_command(
    router: RouterOption,
    namespace: NamespaceOption = "/robassistant",
    domain_id: DomainIdOption = None,
    ros_distro: RosDistroOption = "humble",
    node_name: Annotated[str, typer.Option(
        "--node-name", help="the bridge's ROS node name")] = "robethichor_reasoner",
    listen: Annotated[list[str] | None, typer.Option(
        "--listen", help="Zenoh endpoint to listen on for direct peer links (repeatable; "
        "default: none, everything goes through the router)")] = None,
    zenoh_config: Annotated[Path | None, typer.Option(
        "--zenoh-config", help="a JSON object of extra Zenoh configuration paths to values, "
        "e.g. TLS to the router (docs/zenoh-security.md)")] = None,
    domain: Annotated[list[Path] | None, typer.Option(
        "--domain", help="domain ontology or the paper's JSON domain files (repeatable; "
        "default: the bundled ontologies); the ROS names of context attributes are added")
    ] = None,
    free_contexts: Annotated[bool, typer.Option(
        "--free-contexts", help="let a context name the ontologies do not know (in a profile "
        "or a location) mint a context class, as RobEthiChor-ROS does; default: an error, "
        "except with a domain of the paper's JSON files")] = False,
    log_level: Annotated[str, typer.Option(
        "--log-level", help="debug, info, warning or error")] = "info",
) -> None:
    """Take the place of a RobEthiChor-ROS robot's context and ethics managers, over rmw_zenoh."""
    from robethichor.ros import RosBridge, RosReasoner, load_bridge_domain

    if log_level.lower() not in {"debug", "info", "warning", "error"}:
        raise InputError(f"--log-level: unknown level {log_level!r}", term=log_level)
    config = bridge_config(router=router, namespace=namespace, domain_id=domain_id,
                           ros_distro=ros_distro, node_name=node_name, listen=listen,
                           zenoh_config=zenoh_config)
    logging.basicConfig(level=log_level.upper(), format="%(levelname)s %(name)s: %(message)s")
    domain_ = load_bridge_domain(domain or (), free_context_names=True if free_contexts else None)
    reasoner = RosReasoner(domain_, name=config.namespace)
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    with RosBridge(reasoner, config) as bridge:
        node = ("" if config.namespace == "/" else config.namespace) + "/" + config.node_name
        typer.echo(json.dumps({
            "ready": True, "node": node, "domain_id": config.domain_id,
            "ros_distro": config.distro.value, "router": list(config.router),
            "active_profile": bridge.key("active_profile"),
        }))
        stop.wait()
