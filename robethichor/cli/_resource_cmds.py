"""``robethichor resource``: run one contended resource's controller (a lift's, a corridor's).

The controller fixes each round's roster from the signed requests that reach
it within the window, collects the pairwise outcomes the robots prove with
the loser's signed acceptance, computes the order (docs/multilateral.md) and
grants the resource to one holder at a time, with a lease and a fencing
number (docs/fleet.md). It runs until Ctrl-C or SIGTERM (exit 0) and prints
one line once it listens, so a script can wait for it.
"""

from __future__ import annotations

import signal
import threading
from pathlib import Path
from typing import Annotated

import typer

from robethichor._errors import InputError

__all__ = ["register"]


def _seconds(value: float, option: str, low: float, high: float) -> float:
    if not low < value <= high:  # also refuses NaN
        raise InputError(f"{option} must be in ({low:g}, {high:g}] seconds, got {value}",
                         term=option)
    return value


def resource_command(
    name: Annotated[str, typer.Option(
        "--name", metavar="NAME", show_default=False,
        help="The resource's name, e.g. lift-1 (robots join its rounds by it).")],
    identity: Annotated[Path, typer.Option(
        "--identity", metavar="KEY", show_default=False,
        help="The resource's private key (robethichor identity new NAME): it signs rosters, "
        "orders and grants.")],
    trust: Annotated[Path, typer.Option(
        "--trust", metavar="DIR", show_default=False,
        help="Folder of the public keys (NAME.pub) of the robots it serves.")],
    connect: Annotated[list[str], typer.Option(
        "--connect", metavar="ENDPOINT", show_default=False,
        help="Router endpoint, e.g. tcp/127.0.0.1:7447 (repeat).")],
    window: Annotated[float, typer.Option(
        "--window", metavar="S",
        help="How long a round takes requests after the first one.")] = 0.2,
    lease: Annotated[float, typer.Option(
        "--lease", metavar="S",
        help="How long a grant lasts unless released (the holder stops earlier).")] = 2.0,
    decide: Annotated[float, typer.Option(
        "--decide", metavar="S",
        help="How long after the roster the order waits for the pairs' proofs; an "
        "unproven pair is then first come (longer on a loaded machine).")] = 5.0,
    state: Annotated[Path | None, typer.Option(
        "--state", metavar="FILE",
        help="SQLite file of the grant state: after a restart it waits only for the "
        "lease it had granted (without it: one full lease).")] = None,
    zenoh_config: Annotated[Path | None, typer.Option(
        "--zenoh-config", metavar="FILE",
        help="A JSON object of extra Zenoh configuration paths to values, e.g. user/"
        "password authentication to the routers (docs/zenoh-security.md).")] = None,
) -> None:
    """Run a resource's controller: rosters, k-party orders, one grant at a time."""
    from robethichor.fleet import ResourceNode
    from robethichor.negotiation import GrantConfig
    from robethichor.transport import Identity, TrustStore, valid_name, zenoh_options_file

    if not valid_name(name):
        raise InputError(f"not a resource name: {name!r} ([A-Za-z0-9_.-]{{1,64}})", term=name)
    if not connect:
        raise InputError("give at least one --connect router endpoint", term="--connect")
    for value in connect:
        if "/" not in value or value.startswith("/"):
            raise InputError(f"--connect takes a Zenoh endpoint such as tcp/127.0.0.1:7447, "
                             f"got {value!r}", term=value)
    config = GrantConfig(window=_seconds(window, "--window", 0, 60),
                         lease=_seconds(lease, "--lease", 0, 3600),
                         decide=_seconds(decide, "--decide", 0, 3600))
    key = Identity.load(identity, name=name)
    store = TrustStore.load(trust)
    own = store.keys(name)
    if own and not any(k.public_bytes_raw() == key.public.public_bytes_raw() for k in own):
        raise InputError(f"the trust folder binds another key to {name!r} than the identity",
                         source=identity)
    if state is not None and state.exists() and not state.is_file():
        raise InputError("the state file is not a file", source=state)
    node = ResourceNode(name, key, store, connect, config=config, state=state,
                        zenoh_options=zenoh_options_file(zenoh_config))
    stop = threading.Event()
    previous = signal.signal(signal.SIGTERM, lambda *_: stop.set())
    node.start()
    try:
        typer.echo(f"resource {name} ready on {', '.join(connect)}")
        while not stop.wait(0.2):
            pass
    except KeyboardInterrupt:
        pass
    finally:
        signal.signal(signal.SIGTERM, previous)
        node.close()


def register(app: typer.Typer) -> None:
    """Add ``resource`` to ``app``."""
    app.command("resource")(resource_command)
