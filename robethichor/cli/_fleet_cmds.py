"""``robethichor router``, ``fleet`` and ``fleet-acl``: routers, many robots per process, ACLs.

``router`` runs a Zenoh router (the same engine as the standard ``zenohd``)
on explicit endpoints until Ctrl-C or SIGTERM; robots and other routers
connect to it. ``fleet SPEC.json`` hosts the agents a spec file lists in this
process (``robethichor.agent.AgentHost``: each an ordinary agent with its own
identity and authenticated Zenoh session, the runtime ``robethichor agent``
serves over REST), plays their visits to resources and prints one JSON object
with every robot's rounds and the process's memory per robot.
"""

from __future__ import annotations

import contextlib
import json
import signal
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from robethichor._errors import InputError, RuntimeFailure

if TYPE_CHECKING:
    from robethichor.agent import Hold, RoundRecord

__all__ = ["loopback_site", "register"]


def _endpoints(values: list[str], option: str) -> list[str]:
    for value in values:
        if "/" not in value or value.startswith("/"):
            raise InputError(f"{option} takes a Zenoh endpoint such as tcp/127.0.0.1:7447, "
                             f"got {value!r}", term=value)
    return values


def _rss_kib() -> int:
    """This process's resident memory in KiB (Linux), 0 where it is not known."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except OSError:
        pass
    return 0


@contextlib.contextmanager
def loopback_site(resource: str, key: Path, trust: Path, window: float) -> Iterator[str]:
    """A router and ``resource``'s controller on 127.0.0.1, for ``demo --robots``.

    Yields the router's endpoint; both stop when the block ends. The
    controller keeps its grant state next to its key (a fresh file: it grants
    at once instead of waiting one lease).
    """
    from robethichor.agent import free_port
    from robethichor.fleet import ResourceNode, open_router
    from robethichor.negotiation import GrantConfig
    from robethichor.transport import Identity, TrustStore

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = open_router([endpoint])
    try:
        node = ResourceNode(resource, Identity.load(key, name=resource), TrustStore.load(trust),
                            [endpoint], config=GrantConfig(window=window),
                            state=key.parent / f"{resource}.sqlite")
        with node:
            yield endpoint
    finally:
        router.close()  # type: ignore[no-untyped-call]  # zenoh's stub: close() unannotated


def router_command(
    listen: Annotated[list[str], typer.Option(
        "--listen", metavar="ENDPOINT",
        help="An endpoint to listen on, e.g. tcp/0.0.0.0:7447 (repeat; at least one).")],
    connect: Annotated[list[str], typer.Option(
        "--connect", metavar="ENDPOINT",
        help="Another router to link to (another floor, building or site; repeat).")] = [],  # noqa: B006
    lease_ms: Annotated[int, typer.Option(
        "--lease-ms", metavar="MS", help="Link lease: a silent link is closed after it.")] = 1000,
    users: Annotated[Path | None, typer.Option(
        "--users", metavar="FILE",
        help="Zenoh user/password dictionary (user:password per line): clients must "
        "authenticate.")] = None,
    acl: Annotated[Path | None, typer.Option(
        "--acl", metavar="FILE.json",
        help="Access-control block to enforce (robethichor fleet-acl writes one).")] = None,
    zenoh_config: Annotated[Path | None, typer.Option(
        "--zenoh-config", metavar="FILE",
        help="A JSON object of extra Zenoh configuration paths to values, e.g. this "
        "router's fixed \"id\" (fleet-acl --router-id) and the user/password it logs in "
        "to the routers it connects to with.")] = None,
) -> None:
    """Run a Zenoh router for a fleet until Ctrl-C or SIGTERM (exit 0)."""
    from robethichor.fleet import open_router
    from robethichor.transport import zenoh_options_file

    if not listen:
        raise InputError("give at least one --listen endpoint, e.g. tcp/127.0.0.1:7447",
                         term="--listen")
    _endpoints(listen, "--listen")
    _endpoints(connect, "--connect")
    if not 100 <= lease_ms <= 600_000:
        raise InputError(f"--lease-ms must be in [100, 600000], got {lease_ms}")
    if users is not None and not users.is_file():
        raise InputError("no such users file", source=users)
    access = None
    if acl is not None:
        try:
            access = json.loads(acl.read_text(encoding="utf-8"))
            if not isinstance(access, dict) or "rules" not in access:
                raise ValueError
        except (OSError, UnicodeDecodeError, ValueError):
            raise InputError("--acl must name a JSON access-control block with 'rules'",
                             source=acl) from None
    options = zenoh_options_file(zenoh_config)
    try:
        router = open_router(listen, connect=connect, lease_ms=lease_ms, access_control=access,
                             users_file=str(users.resolve()) if users is not None else None,
                             zenoh_options=options)
    except Exception as error:  # zenoh reports a bad or busy endpoint as ZError
        raise RuntimeFailure(f"cannot start the router: {error}") from None
    stop = threading.Event()
    previous = signal.signal(signal.SIGTERM, lambda *_: stop.set())
    typer.echo(f"router listening on {', '.join(listen)}", err=False)
    try:
        while not stop.wait(0.2):
            pass
    except KeyboardInterrupt:
        pass
    finally:
        signal.signal(signal.SIGTERM, previous)
        router.close()  # type: ignore[no-untyped-call]  # zenoh's stub: close() unannotated


def fleet_command(
    spec: Annotated[Path, typer.Argument(metavar="SPEC.json", show_default=False,
                                         help="The robots to host (see docs/fleet.md).")],
    connect: Annotated[list[str], typer.Option(
        "--connect", metavar="ENDPOINT", help="Router endpoint (repeat).")] = [],  # noqa: B006
    timeout: Annotated[float, typer.Option(
        "--timeout", metavar="S", help="Stop after S seconds whatever happens.")] = 30.0,
    out: Annotated[Path | None, typer.Option(
        "--out", metavar="FILE", help="Write the JSON there instead of stdout.")] = None,
    start_on_stdin: Annotated[bool, typer.Option(
        "--start-on-stdin", help="Once every robot is configured, print 'fleet ready' on "
        "stderr and wait for a line on stdin before the visits start (several hosts "
        "start together).")] = False,
    events: Annotated[bool, typer.Option(
        "--events", help="Print one JSON line on stdout as each robot learns its order and "
        "as each hold starts and ends (monotonic clock of this machine), so a watcher "
        "has every holding interval even if this process is killed; give --out for the "
        "result.")] = False,
) -> None:
    """Host the spec's agents in this process, play their visits; print their rounds."""
    import sys

    from robethichor.agent import AgentHost, load_fleet_spec
    from robethichor.ontology import load_domain

    if not connect:
        raise InputError("give at least one --connect router endpoint", term="--connect")
    _endpoints(connect, "--connect")
    if not 0 < timeout <= 3600:
        raise InputError(f"--timeout must be in (0, 3600] seconds, got {timeout}")
    if events and out is None:
        raise InputError("--events prints on stdout: give --out for the result",
                         term="--events")
    fleet = load_fleet_spec(spec)
    domain = load_domain(list(fleet.domain) or None)
    before = _rss_kib()
    began = time.monotonic()
    # A pair's session may take this long: dozens of robots share the host's cores,
    # and a session cut short ends without agreement, so only first come.
    host = AgentHost(fleet.robots, domain=domain, trust=fleet.trust, connect=connect,
                     timeout=min(30.0, timeout), on_hold=_print_hold if events else None,
                     on_order=_print_order if events else None, state=fleet.state)
    try:
        host.configure()
        opened = _rss_kib()
        if start_on_stdin:
            print(f"fleet ready: {len(fleet.robots)} robots", file=sys.stderr, flush=True)
            sys.stdin.readline()
        results = host.run(timeout=max(1.0, timeout - (time.monotonic() - began)))
        after = _rss_kib()
    finally:
        host.close()
    payload: dict[str, Any] = {
        "robots": results,
        "seconds": time.monotonic() - began,
        "memory": {"rss_before_kib": before, "rss_opened_kib": opened, "rss_after_kib": after,
                   "per_robot_kib": (after - before) / len(fleet.robots)},
    }
    text = json.dumps(payload)
    if out is not None:
        out.write_text(text)
    else:
        typer.echo(text)


_PRINTING = threading.Lock()


def _event(data: dict[str, Any]) -> None:
    with _PRINTING:  # one whole line per event, whichever robot's thread prints it
        print(json.dumps(data), flush=True)


def _print_hold(robot: str, record: RoundRecord, hold: Hold) -> None:
    """``--events``: a hold as it starts (no ``end``) and as it ends."""
    _event({"event": "hold", "robot": robot, "resource": record.resource,
            "round": record.round, **hold.to_json()})


def _print_order(robot: str, record: RoundRecord) -> None:
    """``--events``: the order this robot learnt, with the roster it was computed for."""
    _event({"event": "order", "robot": robot, "resource": record.resource,
            "round": record.round, "roster": [name for name, _ in record.roster],
            "order": list(record.order), "reasons": list(record.reasons),
            "unfinished": sorted(record.failed), "at": record.ordered_mono})


def _spec_resources(path: Path) -> dict[str, set[str]]:
    """Each robot of a fleet spec and the resources it visits (for ``fleet-acl``)."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        robots = data["robots"]
        found: dict[str, set[str]] = {}
        for entry in robots:
            visits = entry.get("visits", [])
            names = [v["resource"] for v in visits] if visits else [entry["resource"]]
            found.setdefault(str(entry["name"]), set()).update(str(n) for n in names)
    except OSError:
        raise InputError("no such fleet spec file", source=path) from None
    except (UnicodeDecodeError, ValueError, KeyError, TypeError, AttributeError):
        raise InputError("a fleet spec is a JSON object with a 'robots' list, each robot "
                         "with a 'name' and its 'visits'", source=path) from None
    return found


def fleet_acl_command(
    spec: Annotated[Path, typer.Argument(metavar="SPEC.json", show_default=False,
                                         help="The fleet's robots (as for robethichor fleet).")],
    router_id: Annotated[list[str], typer.Option(
        "--router-id", metavar="ZID",
        help="Zenoh id of a router of the mesh (repeat): links between routers carry "
        "everything (docs/fleet.md).")] = [],  # noqa: B006
) -> None:
    """Print the routers' access-control block: each robot may use only its own keys."""
    from robethichor.fleet import fleet_acl

    try:
        block = fleet_acl(_spec_resources(spec), routers=router_id)
    except ValueError as error:
        raise InputError(str(error), source=spec) from None
    typer.echo(json.dumps(block, indent=2))


def register(app: typer.Typer) -> None:
    """Add ``router``, ``fleet`` and ``fleet-acl`` to ``app``."""
    app.command("router")(router_command)
    app.command("fleet")(fleet_command)
    app.command("fleet-acl")(fleet_acl_command)
