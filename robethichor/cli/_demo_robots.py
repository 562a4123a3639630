"""``robethichor demo --robots K``: K robots at the airport's lift, one k-party round.

K agents (the bundled personas A, B, C, ... at the airport, each an ordinary
``Agent`` hosted in this process, ``_host``) and one resource, ``lift``, its
own controller (``robethichor resource``'s, started by ``infrastructure``:
the demo command passes ``_fleet_cmds.loopback_site``), all on
loopback behind one router. The robots arrive together, in alphabetical
order, a few milliseconds apart: each sends its signed request, the lift fixes
the roster, every pair negotiates over its authenticated bilateral session,
the losers' signed concessions go to the lift, and the lift grants itself to
one robot at a time, each using it for a short ride and releasing it.

Printed: the order with the reason of each place, and every robot's holding
interval (milliseconds after the first grant). ``--json`` prints one object:
``order`` (the personas' letters, first to last), ``holds`` and
``rounds_per_pair``. Exit 0 when every robot was served once and no two holds
overlap, 3 otherwise. Each run makes throwaway identities (the robots' and the
lift's) that trust each other, removed at the end.
"""

from __future__ import annotations

import contextlib
import json
import shutil
import string
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from robethichor._errors import InputError, RuntimeFailure
from robethichor._resources import data_dir
from robethichor.agent import AgentHost, DocumentKind, HostedRobot, Visit, throwaway_identities
from robethichor.ontology import load_domain
from robethichor.transport import Identity, TrustStore

__all__ = ["LIFT", "Infrastructure", "robots_demo", "run_robots_demo"]

#: The resource of the demo.
LIFT = "lift"
#: Bounds of ``--robots``: the bundled personas are A to J.
MIN_ROBOTS, MAX_ROBOTS = 2, 10
#: How far apart the robots' first requests leave (their arrival order is alphabetical).
STAGGER = 0.02
#: How long each robot rides the lift (seconds from its grant).
RIDE = 0.05

#: Starts a router and the lift's controller on loopback, given the lift's key file and
#: the trust folder; yields the router's endpoint; stops both when the block ends.
Infrastructure = Callable[[str, Path, Path, float], contextlib.AbstractContextManager[str]]


def _robot(letter: str) -> str:
    return f"robot-{letter.lower()}"


def _documents(letter: str) -> tuple[tuple[DocumentKind, Path], ...]:
    base = data_dir("examples") / "replication"
    persona = base / "personas" / letter
    return ((DocumentKind.PROFILE, persona / "ethic_profiles.ttl"),
            (DocumentKind.STATUS, persona / "user_status_airport.ttl"),
            (DocumentKind.CONTEXT, base / "airport" / "context.ttl"))


@contextlib.contextmanager
def _identities(names: list[str]) -> Iterator[tuple[Path, dict[str, Path]]]:
    trust, keys = throwaway_identities(names)
    try:
        yield trust, keys
    finally:
        shutil.rmtree(trust.parent, ignore_errors=True)


def _check(k: int) -> None:
    if not MIN_ROBOTS <= k <= MAX_ROBOTS:
        raise InputError(f"--robots takes {MIN_ROBOTS} to {MAX_ROBOTS} robots (the bundled "
                         f"personas A to J), got {k}", term="--robots")


def robots_demo(k: int, *, infrastructure: Infrastructure, timeout: float = 60.0) -> dict[str, Any]:
    """Run the K-robot round; the report (order, reasons, holds, rounds per pair)."""
    _check(k)
    letters = list(string.ascii_uppercase[:k])
    names = [_robot(letter) for letter in letters]
    deadline = time.monotonic() + timeout
    holds: list[dict[str, Any]] = []
    lock = threading.Lock()

    def on_hold(name: str, _record: Any, hold: Any) -> None:
        if hold.end is not None:
            with lock:
                holds.append({"robot": name, "start": hold.start, "end": hold.end,
                              "fencing": hold.fencing})

    # The window must hold every arrival, on a loaded machine too.
    window = 0.3 + STAGGER * k
    with _identities([*names, LIFT]) as (trust_dir, keys), \
            infrastructure(LIFT, keys[LIFT], trust_dir, window) as endpoint:
        trust = TrustStore.load(trust_dir)
        robots = [HostedRobot(name=name, identity=Identity.load(keys[name], name=name),
                              documents=_documents(letter),
                              visits=(Visit(LIFT, at=index * STAGGER, use_for=RIDE),))
                  for index, (letter, name) in enumerate(zip(letters, names, strict=True))]
        host = AgentHost(robots, domain=load_domain(None), trust=trust, connect=[endpoint],
                         timeout=10.0, on_hold=on_hold)
        try:
            host.configure()
            rounds = host.run(timeout=max(1.0, deadline - time.monotonic()))
        finally:
            host.close()
    return _report(letters, names, rounds, holds)


def _report(letters: list[str], names: list[str], rounds: dict[str, list[dict[str, Any]]],
            holds: list[dict[str, Any]]) -> dict[str, Any]:
    letter_of = dict(zip(names, letters, strict=True))
    records = {name: rounds[name][0] for name in names if rounds.get(name)}
    orders = {tuple(r.get("order") or ()) for r in records.values()}
    if len(orders) != 1 or not next(iter(orders)):
        raise RuntimeFailure(f"the robots did not all learn one order: {sorted(orders)}")
    (order,) = orders
    reference = records[order[0]]
    first = min((h["start"] for h in holds), default=0.0)
    shown = sorted(({"robot": letter_of[h["robot"]], "start_ms": (h["start"] - first) * 1e3,
                     "end_ms": (h["end"] - first) * 1e3, "fencing": h["fencing"]}
                    for h in holds), key=lambda h: h["start_ms"])
    overlaps = sum(1 for a, b in zip(shown, shown[1:], strict=False)
                   if b["start_ms"] < a["end_ms"])
    pairs: dict[str, int] = {}
    for name in names:
        for pair in records.get(name, {}).get("pairs", ()):
            key = "-".join(sorted((letter_of[name], letter_of.get(pair["peer"], pair["peer"]))))
            pairs.setdefault(key, pair["rounds"])
    arrivals = {letter_of[m["name"]]: m["arrival"] for m in reference.get("roster", ())}
    return {
        "order": [letter_of[name] for name in order],
        "places": [{"position": p["position"], "robot": letter_of[p["name"]],
                    "reason": _lettered(p["reason"], letter_of)}
                   for p in reference.get("places", ())],
        "holds": shown,
        "rounds_per_pair": dict(sorted(pairs.items())),
        "arrivals": arrivals,
        "served": sorted(letter_of[h["robot"]] for h in holds),
        "overlaps": overlaps,
    }


def _lettered(text: str, letter_of: dict[str, str]) -> str:
    """A reason with the robots' names replaced by their personas' letters."""
    for name in sorted(letter_of, key=len, reverse=True):
        text = text.replace(name, letter_of[name])
    return text


def run_robots_demo(k: int, *, infrastructure: Infrastructure, timeout: float = 60.0,
                    json_output: bool = False) -> int:
    """``demo --robots K``: print the report; 0 when all were served, one at a time."""
    _check(k)
    if not json_output:
        print(f"starting {k} robots and the lift on 127.0.0.1 ...", file=sys.stderr)
    report = robots_demo(k, infrastructure=infrastructure, timeout=timeout)
    ok = report["overlaps"] == 0 and sorted(report["served"]) == sorted(report["order"])
    if json_output:
        print(json.dumps({key: report[key] for key in ("order", "holds", "rounds_per_pair")}))
        return 0 if ok else 3
    _print_human(report)
    return 0 if ok else 3


def _print_human(report: dict[str, Any]) -> None:
    from rich.console import Console
    from rich.table import Table

    console = Console()
    table = Table(title=f"order of access to the lift ({len(report['order'])} robots, "
                  "airport personas, arriving in alphabetical order)")
    table.add_column("place", justify="right")
    table.add_column("robot")
    table.add_column("why")
    for place in report["places"]:
        table.add_row(str(place["position"]), place["robot"], place["reason"])
    console.print(table)
    holds = Table(title="who held the lift, when (ms after the first grant)")
    for column in ("robot", "from", "to", "fencing"):
        holds.add_column(column)
    for hold in report["holds"]:
        holds.add_row(hold["robot"], f"{hold['start_ms']:.1f}", f"{hold['end_ms']:.1f}",
                      str(hold["fencing"]))
    console.print(holds)
    pairs = ", ".join(f"{pair} {n}" for pair, n in report["rounds_per_pair"].items())
    console.print(f"rounds per pair: {pairs}")
    console.print("overlapping holds: " + str(report["overlaps"]))
