"""Sites: Zenoh routers, the routers' access control, and the resource's controller.

At the agent level of the layers (above transport and negotiation). The
robots are ordinary agents (``robethichor.agent``; ``robethichor fleet``
hosts several in one process); what is here is what a site adds: routers and
their clients' configuration (``robethichor router``), the ACL that keeps each
robot to its own keys (``robethichor fleet-acl``), and the resource's
controller over Zenoh (``robethichor resource``), whose decisions are the
pure ``robethichor.negotiation.ResourceController``'s. See docs/fleet.md.
"""

from ._acl import fleet_acl
from ._resource import ResourceNode
from ._routers import client_config, open_router, router_config

__all__ = ["ResourceNode", "client_config", "fleet_acl", "open_router", "router_config"]
