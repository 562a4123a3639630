"""The responder process of ``benchmarks/bench_zenoh.py`` (benchmark scaffolding).

``python benchmarks/_bench_peer.py --name bob --listen tcp/127.0.0.1:PORT
--scenarios FILE (--identity KEY --trust DIR | --insecure) [--zenoh-option PATH=JSON]...``
opens a
:class:`ZenohTransport`, answers one HELLO per scenario in the file's order
(each scenario is a party as JSON: weights and conditions, so this process
loads no ontology), echoes
``robethichor/bench/ping`` on ``robethichor/bench/pong`` so the benchmark can
measure Zenoh's own latency between the same two processes, prints ``ready``
and runs until stdin closes.
"""

from __future__ import annotations

import argparse
import json
import sys
import threading
from pathlib import Path
from typing import Any

import zenoh

from robethichor.agent import party_from_json as decode_party
from robethichor.agent import party_to_json as encode_party
from robethichor.negotiation import Party, strategy_from_name
from robethichor.transport import Answer, Identity, Refusal, TrustStore, ZenohTransport

PING = "robethichor/bench/ping"
PONG = "robethichor/bench/pong"


def party_to_json(party: Party) -> dict[str, Any]:
    """A party as JSON in the agent's one party codec (``PUT /party``), with its name."""
    return {"name": party.name, **json.loads(encode_party(party))}


def party_from_json(data: dict[str, Any]) -> Party:
    return decode_party(json.dumps(data).encode(), name=str(data["name"]))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="_bench_peer.py")
    parser.add_argument("--name", required=True)
    parser.add_argument("--listen", action="append", default=[])
    parser.add_argument("--connect", action="append", default=[])
    parser.add_argument("--scenarios", required=True, type=Path)
    parser.add_argument("--strategy", default="declared")
    parser.add_argument("--identity", type=Path)
    parser.add_argument("--trust", type=Path)
    parser.add_argument("--insecure", action="store_true")
    parser.add_argument("--zenoh-option", action="append", default=[], metavar="PATH=JSON",
                        help="a Zenoh configuration key, as an agent's zenoh_config file sets it")
    args = parser.parse_args(argv)

    strategy = strategy_from_name(args.strategy)
    spec = json.loads(args.scenarios.read_text())
    parties = [(party_from_json(s["party"]), float(s["arrival"])) for s in spec["scenarios"]]
    lock = threading.Lock()
    position = [0]

    def provide(peer: str, tasks: tuple[str, ...]) -> Answer | Refusal:
        with lock:
            if position[0] >= len(parties):
                return Refusal("no more parties")
            party, arrival = parties[position[0]]
            position[0] += 1
        return Answer(party, strategy, arrival)

    options = {}
    for item in args.zenoh_option:
        path, _, value = item.partition("=")
        options[path] = json.loads(value)
    identity = None if args.insecure else Identity.load(args.identity, name=args.name)
    trust = None if args.insecure else TrustStore.load(args.trust)
    transport = ZenohTransport.open(name=args.name, listen=args.listen, connect=args.connect,
                                    identity=identity, trust=trust, insecure=args.insecure,
                                    zenoh_options=options or None)
    try:
        transport.serve(provide)
        z = transport._z
        pong = z.declare_publisher(PONG, priority=zenoh.Priority.INTERACTIVE_HIGH, express=True)
        ping = z.declare_subscriber(PING, lambda s: pong.put(s.payload))
        print("ready", flush=True)
        sys.stdin.read()  # the parent closes our stdin to stop us
        ping.undeclare()
        pong.undeclare()
    finally:
        transport.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
