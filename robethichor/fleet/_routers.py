"""Zenoh routers and the clients of robots and resources: one configuration for both.

Robots and resource controllers connect as Zenoh *clients* to one or more
*routers* (``robethichor router``), so a site spans floors and buildings the
way Zenoh routers do (docs/fleet.md). Both configurations are the transport's
one builder (``robethichor.transport.zenoh_config``) with another mode, so the
safety settings (multicast scouting off, a short link lease, a 1 MiB
reassembly limit) and the handling of ``--zenoh-config`` overrides are the
agents' own. With ``users_file`` clients must authenticate (user/password),
and ``access_control`` (``fleet_acl``) limits each one to its own keys.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

import zenoh

from robethichor.transport import JsonValue, ZenohOptions, zenoh_config

__all__ = ["client_config", "open_router", "router_config"]


def router_config(listen: Iterable[str], *, connect: Iterable[str] = (), lease_ms: int = 1000,
                  zenoh_options: ZenohOptions | None = None,
                  access_control: Mapping[str, JsonValue] | None = None,
                  users_file: str | None = None) -> zenoh.Config:
    """A Zenoh router on explicit endpoints; ``connect`` links it to other routers.

    ``users_file`` is Zenoh's user/password dictionary (``user:password`` per
    line): clients must then authenticate; ``access_control`` is an ACL block
    such as ``fleet_acl`` makes.

    ``scouting/delay`` is 0: Zenoh's default holds a router's open for 0.5 s of
    scouting, and with multicast off and no gossip autoconnect for routers
    there is nothing to find (its ``connect`` links come up on their own, with
    retries); ``zenoh_options`` may set it back.
    """
    return zenoh_config(mode="router", listen=listen, connect=connect, lease_ms=lease_ms,
                        zenoh_options={"scouting/delay": 0, **(zenoh_options or {})},
                        access_control=access_control, users_file=users_file)


def client_config(connect: Iterable[str], *, lease_ms: int = 1000,
                  zenoh_options: ZenohOptions | None = None) -> zenoh.Config:
    """A robot's or a resource's Zenoh client configuration: it reaches the site's routers."""
    return zenoh_config(mode="client", connect=connect, lease_ms=lease_ms,
                        zenoh_options=zenoh_options)


def open_router(listen: Iterable[str], *, connect: Iterable[str] = (), lease_ms: int = 1000,
                zenoh_options: ZenohOptions | None = None,
                access_control: Mapping[str, JsonValue] | None = None,
                users_file: str | None = None) -> zenoh.Session:
    """Start a router in this process (close the returned session to stop it)."""
    return zenoh.open(router_config(listen, connect=connect, lease_ms=lease_ms,
                                    zenoh_options=zenoh_options,
                                    access_control=access_control, users_file=users_file))
