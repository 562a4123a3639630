"""Fleets: k-party rounds for shared resources over Zenoh routers, many robots per process.

At the agent level of the layers (above transport and negotiation): the
decisions are the pure ``robethichor.negotiation.QueueMember``'s, and this
package only moves its messages over Zenoh, feeds it time and liveliness, and
starts routers (``robethichor router``). See docs/fleet.md.
"""

from ._acl import fleet_acl
from ._admission import Admission, Token, decide, group_key
from ._resource import ResourceNode
from ._signing import FleetSigner, fleet_identities
from ._spec import dump_spec, load_spec
from ._zenoh import (
    FleetHost,
    FleetRobot,
    RobotSpec,
    alive_key,
    all_key,
    client_config,
    open_router,
    roster_digest,
    router_config,
    to_key,
)

__all__ = [
    "Admission",
    "FleetHost",
    "FleetRobot",
    "FleetSigner",
    "ResourceNode",
    "RobotSpec",
    "Token",
    "all_key",
    "alive_key",
    "client_config",
    "decide",
    "dump_spec",
    "fleet_acl",
    "fleet_identities",
    "group_key",
    "load_spec",
    "open_router",
    "roster_digest",
    "router_config",
    "to_key",
]
