"""robethichor as a plugin for RobEthiChor-ROS robots, live over rmw_zenoh (no ROS needed).

* ``RosReasoner`` — the pure state machine that takes the place of the
  robot's Ethical Context Manager and Ethics Manager: the paper's JSON in,
  through SHACL, rules and SPARQL, the JSON its Negotiation Manager reads out;
* ``RosBridge`` / ``BridgeConfig`` — that reasoner on a ROS 2 graph, joined
  through a Zenoh router with rmw_zenoh's conventions (``robethichor ros-bridge``);
* ``TypeSupport`` — CDR and RIHS01 type hashes from the shipped ``.msg``/``.srv``
  definitions; ``RosDistro`` picks Humble's placeholder or Jazzy's hashes;
* ``load_bridge_domain`` — the bundled domain plus the ROS names of context
  attributes (``ros-names.ttl``);
* optional mixed fleets: ``RosCompatNegotiator`` (RobEthiChor-ROS's own,
  unauthenticated negotiation protocol as a pure state machine),
  ``compat_negotiator`` (one from a party), ``RosCompatNode`` (it on
  ``/negotiation_msgs``), ``RosCompatTransport`` (that node as the agent's
  transport, for ``robethichor agent --ros-compat``).

See docs/ros.md.
"""

from __future__ import annotations

from ._bridge import REPORT, BridgeConfig, RosBridge
from ._compat import CompatOutcome, CompatResult, RosCompatNegotiator, compat_negotiator
from ._compat_node import RosCompatNode, RosCompatTransport
from ._reasoner import ROS_NAMES, Outcome, Report, RosReasoner, load_bridge_domain
from ._types import HUMBLE_TYPE_HASH, MalformedMessage, RosDistro, TypeSupport, dds_type_name

__all__ = [
    "HUMBLE_TYPE_HASH",
    "REPORT",
    "ROS_NAMES",
    "BridgeConfig",
    "CompatOutcome",
    "CompatResult",
    "MalformedMessage",
    "Outcome",
    "Report",
    "RosDistro",
    "RosBridge",
    "RosCompatNegotiator",
    "RosCompatNode",
    "RosCompatTransport",
    "RosReasoner",
    "TypeSupport",
    "compat_negotiator",
    "dds_type_name",
    "load_bridge_domain",
]
