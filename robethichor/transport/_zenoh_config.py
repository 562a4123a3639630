"""The one Zenoh configuration builder, the options file, and the agents' key expressions.

Why one builder: an agent (peer or client), a resource controller (client)
and a router all need the same safety settings - multicast scouting off, a
short link lease, a 1 MiB reassembly limit - and the same way of taking the
operator's ``--zenoh-config`` overrides. Two copies drifted before (one wrapped
Zenoh's errors, the other let a traceback out); ``fleet``'s ``router_config``
and ``client_config`` are now this function with another ``mode``.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Literal, TypeAlias

import zenoh

from robethichor._errors import InputError
from robethichor._limits import read_bounded

__all__ = ["JsonValue", "ZenohEntity", "ZenohOptions", "alive_key", "close_zenoh", "hello_key",
           "put_options", "session_key", "undeclare", "zenoh_config", "zenoh_options_file"]

#: A JSON value as ``json.loads`` returns it (what a Zenoh configuration path takes).
JsonValue: TypeAlias = (
    "str | int | float | bool | None | list[JsonValue] | dict[str, JsonValue]")
#: Zenoh configuration paths (``"transport/link/tls/root_ca_certificate"``) to values.
ZenohOptions: TypeAlias = Mapping[str, JsonValue]

#: What a session declares and must undeclare before it closes.
ZenohEntity: TypeAlias = "zenoh.Subscriber[None] | zenoh.Publisher | zenoh.LivelinessToken"

_PREFIX = "robethichor"
#: Largest message Zenoh reassembles for us (a memory bound against a hostile peer);
#: no session message comes near it (the session layer caps them at 64 KiB).
MAX_ZENOH_MESSAGE = 1 << 20


def hello_key(agent: str) -> str:
    """An initiator's HELLO to agent ``agent``."""
    return f"{_PREFIX}/agents/{agent}/hello"


def session_key(session_id: str, agent: str) -> str:
    """Every later message of session ``session_id`` to agent ``agent``."""
    return f"{_PREFIX}/neg/{session_id}/{agent}"


def alive_key(agent: str) -> str:
    """Agent ``agent``'s liveliness token."""
    return f"{_PREFIX}/alive/{agent}"


def put_options() -> tuple[zenoh.Priority, zenoh.CongestionControl]:
    """The priority and congestion control of every negotiation message.

    BLOCK rather than the default DROP: a turn is worth a short wait for queue
    space rather than a silent drop and a re-send one retransmission period
    later; the queue only stays full on a dead link, which the lease closes
    within about a second. Senders also say ``express=True``: no batching delay.
    """
    return zenoh.Priority.INTERACTIVE_HIGH, zenoh.CongestionControl.BLOCK


def zenoh_options_file(path: Path | None) -> dict[str, JsonValue] | None:
    """``--zenoh-config FILE``: a JSON object of Zenoh configuration paths to values.

    The one reader of that file for the agent, the resource, the fleet, the router and
    the ROS bridge: read bounded (no FIFO or device can hang it), and anything but an
    object keyed by strings is an ``InputError`` naming the file.
    """
    if path is None:
        return None
    raw = read_bounded(path)
    try:
        data = json.loads(raw.decode("utf-8-sig"))
    except UnicodeDecodeError as error:
        raise InputError(f"cannot read the Zenoh options: not UTF-8 ({error.reason})",
                         source=path) from None
    except ValueError as error:
        raise InputError(f"not JSON: {error}", source=path) from None
    if not isinstance(data, dict) or not all(isinstance(k, str) for k in data):
        raise InputError("expected a JSON object of Zenoh configuration paths to values",
                         source=path)
    return data


def _insert(config: zenoh.Config, path: str, value: JsonValue) -> None:
    try:
        config.insert_json5(path, json.dumps(value))
    except zenoh.ZError as error:
        # Zenoh's message ends with the Rust source location; the key is what matters.
        reason = str(error).split(" at /", 1)[0]
        raise InputError(f"Zenoh refuses the configuration key {path!r}: {reason}",
                         term=path) from None


def zenoh_config(
    *,
    mode: Literal["peer", "client", "router"] = "peer",
    listen: Iterable[str] = (),
    connect: Iterable[str] = (),
    multicast_scouting: bool = False,
    lease_ms: int = 1000,
    keep_alive: int = 4,
    zenoh_options: ZenohOptions | None = None,
    access_control: Mapping[str, JsonValue] | None = None,
    users_file: str | None = None,
) -> zenoh.Config:
    """A Zenoh configuration from explicit endpoints, for an agent, a client or a router.

    Multicast scouting is off unless asked for: agents find each other through
    the endpoints they are given, not by broadcasting on every network they
    join. ``lease_ms`` is the link lease (``transport/link/tx/lease``) and
    ``keep_alive`` the keep-alives per lease: a peer that stops answering is
    declared gone after one lease. Zenoh's reassembly limit
    (``transport/link/rx/max_message_size``) is lowered to 1 MiB. A router
    may take ``users_file`` (Zenoh's ``user:password`` dictionary: clients must
    authenticate) and ``access_control`` (an ACL block such as ``fleet_acl``
    makes). ``zenoh_options`` maps more configuration paths to JSON values;
    they are applied last, so they can override any of the above. A value
    Zenoh refuses is an ``InputError`` naming its path.
    """
    config = zenoh.Config()
    _insert(config, "mode", mode)
    _insert(config, "listen/endpoints", list(listen))
    _insert(config, "connect/endpoints", list(connect))
    _insert(config, "scouting/multicast/enabled", bool(multicast_scouting))
    _insert(config, "transport/link/tx/lease", int(lease_ms))
    _insert(config, "transport/link/tx/keep_alive", int(keep_alive))
    _insert(config, "transport/link/rx/max_message_size", MAX_ZENOH_MESSAGE)
    if users_file is not None:
        _insert(config, "transport/auth/usrpwd/dictionary_file", users_file)
    if access_control is not None:
        _insert(config, "access_control", dict(access_control))
    for path, value in (zenoh_options or {}).items():
        _insert(config, path, value)
    return config


def undeclare(entity: ZenohEntity) -> None:
    """Undeclare one entity; on a session that is already closed Zenoh does nothing."""
    entity.undeclare()  # type: ignore[no-untyped-call]  # unannotated in zenoh's stub


def close_zenoh(session: zenoh.Session, entities: Iterable[ZenohEntity]) -> None:
    """Undeclare ``entities`` (a failure there changes nothing), then close ``session``."""
    try:
        for entity in entities:
            undeclare(entity)
    except zenoh.ZError:
        pass
    session.close()  # type: ignore[no-untyped-call]  # unannotated in zenoh's stub
