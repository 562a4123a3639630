"""ROS 2 interface types from the shipped ``.msg``/``.srv`` files: CDR codecs and type hashes.

A ROS 2 robot on rmw_zenoh names every topic and service by its type and the
type's hash (REP-2011 "RIHS01"), and encodes every payload in CDR. Neither is
written by hand here: the definitions are shipped as data
(``robethichor/ros/interfaces``, see its NOTICE), parsed and encoded by
``rosbags`` (a maintained ROS bag and CDR library), and hashed with rosbags'
RIHS01 implementation. Services have no message of their own to hash, so the
type description rosidl generates for them is rebuilt from the definitions as
messages: ``<srv>`` with ``request_message``, ``response_message`` and
``event_message``, and ``<srv>_Event`` with ``info``
(``service_msgs/msg/ServiceEventInfo``) and one-element bounded sequences of
request and response. Two rosidl rules are applied on the way: a ``.msg``
``char`` is ``uint8``, and service types keep their ``pkg/srv/Name`` names
(rosbags files them under ``pkg/srv/msg/Name``, which would change the hash).

Humble's rmw_zenoh does not compute hashes and writes ``TypeHashNotSupported``
in every key expression; Jazzy and later write ``RIHS01_...``. The distro is a
choice of the caller (``RosDistro``).
"""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path
from typing import Any

from robethichor._errors import InputError

__all__ = [
    "HUMBLE_TYPE_HASH",
    "INTERFACES_DIR",
    "NEGOTIATION_SERVICE",
    "STRING",
    "USER_STATUS_SERVICE",
    "MalformedMessage",
    "RosDistro",
    "TypeSupport",
    "dds_type_name",
]

INTERFACES_DIR = Path(__file__).resolve().parent / "interfaces"
STRING = "std_msgs/msg/String"
USER_STATUS_SERVICE = "robethichor_interfaces/srv/UserStatusService"
NEGOTIATION_SERVICE = "robethichor_interfaces/srv/NegotiationService"
HUMBLE_TYPE_HASH = "TypeHashNotSupported"
_EVENT_INFO = "service_msgs/msg/ServiceEventInfo"
#: Largest CDR payload decoded (a profile at n = 300 is about 6 KiB of JSON).
MAX_PAYLOAD = 1 << 20


class RosDistro(StrEnum):
    """The ROS 2 distribution of the robot, which decides the form of type hashes."""

    HUMBLE = "humble"
    JAZZY = "jazzy"


class MalformedMessage(ValueError):
    """A payload that is not a CDR encoding of the expected type."""


def dds_type_name(ros_type: str) -> str:
    """``std_msgs/msg/String`` -> ``std_msgs::msg::dds_::String_`` (the name rmw_zenoh uses)."""
    package, kind, name = _split(ros_type)
    return f"{package}::{kind}::dds_::{name}_"


def _split(ros_type: str) -> tuple[str, str, str]:
    parts = ros_type.split("/")
    if len(parts) != 3 or parts[1] not in {"msg", "srv"} or not all(parts):
        raise InputError(f"not a ROS 2 interface name: {ros_type!r}", term=ros_type)
    return parts[0], parts[1], parts[2]


def _definition(ros_type: str) -> str:
    package, kind, name = _split(ros_type)
    path = INTERFACES_DIR / package / kind / f"{name}.{kind}"
    try:
        return path.read_text(encoding="utf-8")
    except OSError:
        raise InputError("no shipped definition for this interface", source=path,
                         term=ros_type) from None


def _rosidl_names(types: dict[str, Any]) -> dict[str, Any]:
    """Undo rosbags' ``srv/msg/`` renaming and read ``char`` as ``uint8``, as rosidl does."""
    from rosbags.interfaces import Nodetype

    def name(text: str) -> str:
        return text.replace("/srv/msg/", "/srv/")

    def field(desc: Any) -> Any:
        node, rest = desc
        if node == Nodetype.NAME:
            return (node, name(rest))
        if node in (Nodetype.ARRAY, Nodetype.SEQUENCE):
            return (node, (field(rest[0]), rest[1]))
        if node == Nodetype.BASE and rest[0] == "char":
            return (node, ("uint8", rest[1]))
        return desc

    return {
        name(key): (consts, [(fname, field(desc)) for fname, desc in fields])
        for key, (consts, fields) in types.items()
    }


class TypeSupport:
    """The shipped interfaces, registered in one rosbags type store.

    ``type_hash`` is what goes into key expressions and liveliness tokens for
    ``distro``; ``rihs01`` is the REP-2011 hash whatever the distro.
    """

    def __init__(self, distro: RosDistro | str = RosDistro.HUMBLE) -> None:
        from rosbags.typesys import Stores, get_typestore

        self.distro = RosDistro(distro)
        self._store = get_typestore(Stores.EMPTY)
        self._registered: set[str] = set(self._store.fielddefs)
        self._hashes: dict[str, str] = {}

    # -- registration ----------------------------------------------------------

    def _register_text(self, text: str, ros_type: str) -> None:
        from rosbags.typesys import get_types_from_msg

        types = _rosidl_names(get_types_from_msg(text, ros_type))
        for _, fields in types.values():
            for _, desc in fields:
                self._register_nested(desc)
        fresh = {k: v for k, v in types.items() if k not in self._registered}
        if fresh:
            self._store.register(fresh)
            self._registered.update(fresh)

    def _register_nested(self, desc: Any) -> None:
        from rosbags.interfaces import Nodetype

        node, rest = desc
        if node == Nodetype.NAME and rest not in self._registered:
            self.register(rest)
        elif node in (Nodetype.ARRAY, Nodetype.SEQUENCE):
            self._register_nested(rest[0])

    def register(self, ros_type: str) -> None:
        """Register ``ros_type`` (and what it refers to) from its shipped definition."""
        if ros_type in self._registered:
            return
        package, kind, name = _split(ros_type)
        text = _definition(ros_type)
        if kind == "msg":
            self._register_text(text, ros_type)
            return
        request, sep, response = text.partition("\n---")
        if not sep:
            raise InputError("a .srv definition needs a '---' line", term=ros_type)
        request_t, response_t = f"{ros_type}_Request", f"{ros_type}_Response"
        self._register_text(request, request_t)
        self._register_text(response.partition("\n")[2], response_t)
        event_t = f"{ros_type}_Event"
        self._register_text(
            f"{_EVENT_INFO} info\n{request_t}[<=1] request\n{response_t}[<=1] response\n",
            event_t,
        )
        self._register_text(
            f"{request_t} request_message\n{response_t} response_message\n"
            f"{event_t} event_message\n",
            ros_type,
        )

    # -- hashes -----------------------------------------------------------------

    def rihs01(self, ros_type: str) -> str:
        """The REP-2011 type hash of ``ros_type`` (``RIHS01_<sha256>``)."""
        found = self._hashes.get(ros_type)
        if found is None:
            self.register(ros_type)
            found = self._hashes[ros_type] = self._store.hash_rihs01(ros_type)
        return found

    def type_hash(self, ros_type: str) -> str:
        """The hash rmw_zenoh of ``distro`` writes for ``ros_type``."""
        if self.distro is RosDistro.HUMBLE:
            self.register(ros_type)
            return HUMBLE_TYPE_HASH
        return self.rihs01(ros_type)

    # -- CDR ----------------------------------------------------------------------

    def encode(self, ros_type: str, **fields: Any) -> bytes:  # Any: rosbags types at run time
        """CDR (little endian, with its 4-byte encapsulation header) of a ``ros_type`` message."""
        self.register(ros_type)
        message = self._store.types[ros_type](**fields)
        return bytes(self._store.serialize_cdr(message, ros_type))

    def decode(self, ros_type: str, payload: bytes) -> Any:  # Any: rosbags makes the class
        """The ``ros_type`` message in ``payload``; ``MalformedMessage`` if it is not one."""
        self.register(ros_type)
        if len(payload) > MAX_PAYLOAD:
            raise MalformedMessage(f"payload of {len(payload)} bytes exceeds {MAX_PAYLOAD}")
        try:
            return self._store.deserialize_cdr(payload, ros_type)
        except Exception as error:  # rosbags raises struct, index and decode errors alike
            raise MalformedMessage(f"not a CDR {ros_type}: {type(error).__name__}") from None

    def encode_string(self, text: str) -> bytes:
        return self.encode(STRING, data=text)

    def decode_string(self, payload: bytes) -> str:
        return str(self.decode(STRING, payload).data)
