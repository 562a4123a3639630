"""The network side of a negotiation: the session layer, its wire format, and transports.

* ``Session`` — one side of one negotiation as a pure state machine (handshake,
  retransmission, dropped-input counters, timeouts and the first-come-first-
  served fallback that never lets both robots proceed); ``SessionResult``,
  ``Decision``, ``EndReason``, ``SessionConfig``;
* ``Phase`` / ``Event`` — the session's phases and the input it takes in each
  (one table, ``_phases.step``: the next phase or the named ``DropReason``);
* ``Frame`` / ``FrameKind`` / ``split_frame`` / ``join_frame`` — the one frame
  codec of HELLOs, MAC'd envelopes, binary turns and signed statements;
* ``Envelope`` / ``encode`` / ``decode`` / ``DropReason`` — the byte format;
  ``peek_turn`` — what a keyless observer reads in a binary turn frame;
  ``valid_name`` — what may be an agent name (it is spliced into key expressions);
* ``Multiplexer`` — all of one agent's sessions as a pure state machine (which
  HELLO opens a session, crossed HELLOs, deferral); ``Admission`` / ``Limits`` —
  the pure filter in front of it (replayed ids, trust, rate buckets, freshness);
  ``Request`` / ``Provider`` / ``Answer`` / ``Refusal`` / ``Send`` / ``Out`` / ``Ended`` — what
  crosses its border;
* ``Identity`` / ``TrustStore`` / ``SessionAuth`` — robot keys and the trust
  folder that authenticate every session;
* ``seal`` / ``open_frame`` — signed statements (requests, concessions,
  rosters, orders, grants, releases) that any holder of the trust folder can
  check, the frames of the resource's rounds;
* ``ZenohTransport`` — the sessions over Eclipse Zenoh, peer to peer;
  ``zenoh_config`` — the one Zenoh configuration builder (agents, clients,
  routers), ``zenoh_options_file`` — the one reader of ``--zenoh-config``
  (all imported on first use, so the pure layer loads without ``zenoh``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ._admission import Admission, Limits
from ._auth import (
    Identity,
    SessionAuth,
    TrustStore,
    new_identity,
    peek_turn,
    readable_by_others,
)
from ._frames import Frame, FrameKind, join_frame, split_frame
from ._handshake import bound_arrival, commitment, draw_starter, first_come
from ._mux import Multiplexer
from ._mux_types import Answer, Channel, Ended, Out, Provider, Refusal, Request, Send
from ._phases import Event, Phase
from ._session import Decision, Session
from ._session_types import EndReason, SessionConfig, SessionResult, SessionRole
from ._statements import (
    STATEMENT_FRAME,
    open_frame,
    resource_alive_key,
    resource_inbox,
    resource_outbox,
    seal,
    statement_body,
    statement_signature,
)
from ._wire import (
    MAX_ENVELOPE_BYTES,
    DropReason,
    Envelope,
    WireKind,
    decode,
    encode,
    valid_name,
)

if TYPE_CHECKING:
    from ._zenoh import ZenohTransport
    from ._zenoh_config import (
        JsonValue,
        ZenohEntity,
        ZenohOptions,
        close_zenoh,
        put_options,
        zenoh_config,
        zenoh_options_file,
    )

__all__ = [
    "MAX_ENVELOPE_BYTES",
    "STATEMENT_FRAME",
    "open_frame",
    "resource_alive_key",
    "resource_inbox",
    "resource_outbox",
    "seal",
    "statement_body",
    "statement_signature",
    "Admission",
    "Answer",
    "Event",
    "Frame",
    "FrameKind",
    "Phase",
    "join_frame",
    "split_frame",
    "Channel",
    "Ended",
    "Identity",
    "JsonValue",
    "Limits",
    "Multiplexer",
    "Out",
    "Request",
    "Send",
    "SessionAuth",
    "TrustStore",
    "bound_arrival",
    "new_identity",
    "readable_by_others",
    "valid_name",
    "Decision",
    "DropReason",
    "EndReason",
    "Envelope",
    "Provider",
    "Refusal",
    "Session",
    "SessionConfig",
    "SessionResult",
    "SessionRole",
    "WireKind",
    "ZenohEntity",
    "ZenohOptions",
    "ZenohTransport",
    "close_zenoh",
    "commitment",
    "decode",
    "draw_starter",
    "encode",
    "first_come",
    "peek_turn",
    "put_options",
    "zenoh_config",
    "zenoh_options_file",
]

_LAZY = {"ZenohTransport": "_zenoh", "zenoh_config": "_zenoh_config",
         "zenoh_options_file": "_zenoh_config", "JsonValue": "_zenoh_config",
         "ZenohOptions": "_zenoh_config", "put_options": "_zenoh_config",
         "ZenohEntity": "_zenoh_config", "close_zenoh": "_zenoh_config"}


def __getattr__(name: str) -> object:
    """The Zenoh parts on first use (``import zenoh`` is slow and the pure layer needs none)."""
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
