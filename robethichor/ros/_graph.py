"""rmw_zenoh's conventions: names, key expressions, liveliness tokens, QoS and attachments.

Written from rmw_zenoh's design document (``docs/design.md``), so that a ROS 2
node on ``rmw_zenoh_cpp`` and robethichor exchange data without either
knowing the other is not ROS:

* data: ``<domain_id>/<fully qualified name without its leading />/<DDS type
  name>/<type hash>``, e.g. ``0/robot_a/active_profile/std_msgs::msg::dds_::String_/RIHS01_…``;
* discovery: one liveliness token per node
  (``@ros2_lv/<domain>/<zid>/<node id>/<node id>/NN/<enclave>/<namespace>/<node>``)
  and one per publisher (``MP``), subscription (``MS``), service server
  (``SS``) or client (``SC``), which adds the mangled qualified name, the type,
  its hash and the QoS; a mangled name has every ``/`` replaced by ``%``, and
  an empty enclave or namespace is ``%``;
* QoS: the compact form rmw_zenoh's ``qos_to_keyexpr`` writes, fields equal to
  the default left empty; RobEthiChor-ROS creates every publisher and
  subscription with ``depth`` 10 and the other policies at their defaults;
* attachment of every sample, request and reply: sequence number and source
  timestamp (int64 little endian, nanoseconds since the epoch), then the
  16-byte GID with its length, in Zenoh's own serialization format
  (``zenoh.ext``), which is how rmw_zenoh writes it.

A GID is an opaque 16-byte identifier to its receivers; rmw_zenoh derives it
from the entity's liveliness token with XXH3, we derive it from the same token
with BLAKE2b, so it is stable and unique per entity as theirs is.
"""

from __future__ import annotations

import hashlib
import re
from dataclasses import dataclass
from enum import StrEnum

from robethichor._errors import InputError

__all__ = [
    "ADMIN_SPACE",
    "DEFAULT_QOS",
    "Attachment",
    "EntityKind",
    "QoS",
    "data_key",
    "endpoint_token",
    "gid_of",
    "mangle",
    "node_token",
    "qualified_name",
    "valid_namespace",
    "valid_node_name",
]

ADMIN_SPACE = "@ros2_lv"
_TOKEN = r"[A-Za-z_][A-Za-z0-9_]*"
_NAMESPACE = re.compile(rf"/|(/{_TOKEN})+")
_NODE = re.compile(_TOKEN)
_RELATIVE = re.compile(rf"{_TOKEN}(/{_TOKEN})*")


class EntityKind(StrEnum):
    """The entity kinds of rmw_zenoh's liveliness tokens."""

    NODE = "NN"
    PUBLISHER = "MP"
    SUBSCRIPTION = "MS"
    SERVICE = "SS"
    CLIENT = "SC"


def valid_namespace(namespace: str) -> str:
    """``namespace`` as ROS writes it (``/`` or ``/a/b``); InputError otherwise."""
    text = namespace if namespace.startswith("/") else "/" + namespace
    if len(text) > 1:
        text = text.rstrip("/")
    if not _NAMESPACE.fullmatch(text):
        raise InputError(
            f"{namespace!r} is not a ROS namespace: '/' then names of letters, digits and _ "
            "(not starting with a digit), separated by '/'",
            term=namespace,
        )
    return text


def valid_node_name(name: str) -> str:
    if not _NODE.fullmatch(name):
        raise InputError(
            f"{name!r} is not a ROS node name: letters, digits and _, not starting with a digit",
            term=name,
        )
    return name


def qualified_name(namespace: str, name: str) -> str:
    """The fully qualified name of topic or service ``name`` in ``namespace``."""
    if name.startswith("/"):
        body = name[1:]
        prefix = ""
    else:
        body = name
        prefix = "" if namespace == "/" else namespace
    if not _RELATIVE.fullmatch(body):
        raise InputError(f"{name!r} is not a ROS topic or service name", term=name)
    return f"{prefix}/{body}"


def mangle(name: str) -> str:
    """A name as liveliness tokens write it: ``/`` -> ``%``, empty or ``/`` -> ``%``."""
    if not name or name == "/":
        return "%"
    return name.replace("/", "%")


def data_key(domain_id: int, fqn: str, dds_type: str, type_hash: str) -> str:
    """The key expression of a topic or service's data (requests and replies for a service)."""
    return f"{domain_id}/{fqn.strip('/')}/{dds_type}/{type_hash}"


@dataclass(frozen=True, slots=True)
class QoS:
    """The policies rmw_zenoh encodes in a token (defaults: reliable, volatile, keep last)."""

    depth: int = 10
    reliable: bool = True
    transient_local: bool = False

    def encode(self) -> str:
        """``<reliability>:<durability>:<history>,<depth>:<deadline>:<lifespan>:<liveliness>``."""
        reliability = "" if self.reliable else "2"
        durability = "1" if self.transient_local else ""
        return f"{reliability}:{durability}:,{self.depth}:,:,:,,"


DEFAULT_QOS = QoS()


def node_token(
    domain_id: int, zid: str, node_id: int, namespace: str, node: str, enclave: str = ""
) -> str:
    return (
        f"{ADMIN_SPACE}/{domain_id}/{zid}/{node_id}/{node_id}/{EntityKind.NODE}/"
        f"{mangle(enclave)}/{mangle(namespace)}/{node}"
    )


def endpoint_token(
    domain_id: int,
    zid: str,
    node_id: int,
    entity_id: int,
    kind: EntityKind,
    namespace: str,
    node: str,
    fqn: str,
    dds_type: str,
    type_hash: str,
    qos: QoS = DEFAULT_QOS,
    enclave: str = "",
) -> str:
    return (
        f"{ADMIN_SPACE}/{domain_id}/{zid}/{node_id}/{entity_id}/{kind}/"
        f"{mangle(enclave)}/{mangle(namespace)}/{node}/"
        f"{mangle(fqn)}/{mangle(dds_type)}/{mangle(type_hash)}/{qos.encode()}"
    )


def gid_of(token: str) -> bytes:
    """The 16-byte GID of the entity whose liveliness token is ``token``."""
    return hashlib.blake2b(token.encode(), digest_size=16).digest()


@dataclass(frozen=True, slots=True)
class Attachment:
    """What rmw_zenoh attaches to each sample, request and reply."""

    sequence: int
    timestamp_ns: int
    gid: bytes

    def encode(self) -> bytes:
        from zenoh.ext import Int64, z_serialize

        return z_serialize((Int64(self.sequence), Int64(self.timestamp_ns), self.gid)).to_bytes()

    @classmethod
    def decode(cls, data: bytes) -> Attachment:
        """Read an attachment; ValueError when it is not one."""
        from zenoh import ZBytes
        from zenoh.ext import Int64, ZDeserializeError, z_deserialize

        try:
            sequence, stamp, gid = z_deserialize(tuple[Int64, Int64, bytes], ZBytes(data))
        except (ZDeserializeError, TypeError) as error:
            raise ValueError(f"not an rmw_zenoh attachment: {error}") from None
        return cls(int(sequence), int(stamp), bytes(gid))
