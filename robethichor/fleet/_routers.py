"""Zenoh routers and the clients of robots and resources: one configuration for both.

Robots and resource controllers connect as Zenoh *clients* to one or more
*routers* (``robethichor router``), so a site spans floors and buildings the
way Zenoh routers do (docs/fleet.md). Multicast scouting is off: everything
is found through the endpoints given, never by broadcasting on a building's
network. With ``users_file`` clients must authenticate (user/password), and
``access_control`` (``fleet_acl``) limits each one to its own keys.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping
from typing import Any

import zenoh

__all__ = ["client_config", "open_router", "router_config"]


def _common(config: zenoh.Config, lease_ms: int, options: Mapping[str, Any] | None) -> None:
    config.insert_json5("scouting/multicast/enabled", "false")
    config.insert_json5("transport/link/tx/lease", json.dumps(int(lease_ms)))
    config.insert_json5("transport/link/tx/keep_alive", "4")
    config.insert_json5("transport/link/rx/max_message_size", json.dumps(1 << 20))
    for path, value in (options or {}).items():
        config.insert_json5(path, json.dumps(value))


def router_config(listen: Iterable[str], *, connect: Iterable[str] = (), lease_ms: int = 1000,
                  zenoh_options: Mapping[str, Any] | None = None,
                  access_control: Mapping[str, Any] | None = None,
                  users_file: str | None = None) -> zenoh.Config:
    """A Zenoh router on explicit endpoints; ``connect`` links it to other routers.

    Multicast scouting is off: routers and robots find each other through the
    endpoints they are given, never by broadcasting on a building's network.
    ``users_file`` is Zenoh's user/password dictionary (``user:password`` per
    line): clients must then authenticate; ``access_control`` is an ACL block
    such as ``fleet_acl`` makes.
    """
    config = zenoh.Config()
    if users_file is not None:
        config.insert_json5("transport/auth/usrpwd/dictionary_file", json.dumps(users_file))
    if access_control is not None:
        config.insert_json5("access_control", json.dumps(dict(access_control)))
    config.insert_json5("mode", '"router"')
    config.insert_json5("listen/endpoints", json.dumps(list(listen)))
    config.insert_json5("connect/endpoints", json.dumps(list(connect)))
    _common(config, lease_ms, zenoh_options)
    return config


def client_config(connect: Iterable[str], *, lease_ms: int = 1000,
                  zenoh_options: Mapping[str, Any] | None = None) -> zenoh.Config:
    """A robot's Zenoh client configuration: it reaches the fleet through its routers."""
    config = zenoh.Config()
    config.insert_json5("mode", '"client"')
    config.insert_json5("connect/endpoints", json.dumps(list(connect)))
    _common(config, lease_ms, zenoh_options)
    return config


def open_router(listen: Iterable[str], **kwargs: Any) -> zenoh.Session:
    """Start a router in this process (close the returned session to stop it)."""
    return zenoh.open(router_config(listen, **kwargs))
