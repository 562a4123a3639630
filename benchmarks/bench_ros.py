"""ros-bridge latency: a monitored-property change to the new active_profile at the ROS side.

Everything goes through a real Zenoh router on 127.0.0.1 (eclipse-zenoh in
router mode, in a subprocess). zenoh-ros2-sdk plays the ROS robot: it
publishes ``monitored_properties`` and times the ``active_profile`` that comes
back. The bridge runs in this process with the replication package's n = 300
scalability domain and a profile of two contexts (``sim`` and ``sim_b``, the
grades of two published n = 300 profiles), so every location change selects
the other context profile.

Two cases: *revisited* alternates between the two contexts (a context seen
before is not validated again), *new* adds a property that changes every time
(the context is validated with SHACL each time, the already-validated domain
as background: ``_validation._Background``). Beside them, in the same
run, Zenoh's own latency: the same SDK publish answered by a plain Zenoh
session configured as the bridge's (no reasoning), i.e. two hops through the
router. Targets at n = 300, from the change to the new active_profile: at
most 10 ms for a revisited context, at most 2 ms for a new one (issue 20),
each also given as a multiple of Zenoh's two hops. Beside each wall-clock
median, the CPU time this process spent per change (the bridge, the SDK's
ROS side and Zenoh's threads; for the reasoner alone, its own thread): on a
shared machine the wall clock also counts the time other processes held the
cores.

Run: ``python benchmarks/bench_ros.py [--runs 200] [--bundled]`` (``--bundled``: the
bundled airport and hospital ontologies and persona A instead).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from _scalability_data import SCALABILITY, trimmed_domain_files

from robethichor.ros import BridgeConfig, RosBridge, RosReasoner, load_bridge_domain

ROUTER = """
import sys, zenoh
c = zenoh.Config()
c.insert_json5("mode", '"router"')
c.insert_json5("listen/endpoints", '["tcp/127.0.0.1:%d"]')
c.insert_json5("scouting/multicast/enabled", "false")
s = zenoh.open(c)
print("ready", flush=True)
sys.stdin.read()
"""
STRING = "std_msgs/msg/String"


def free_port() -> int:
    """A TCP port that was free on 127.0.0.1 a moment ago (the kernel's pick)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


@contextlib.contextmanager
def router() -> int:
    port = free_port()
    process = subprocess.Popen([sys.executable, "-c", ROUTER % port], stdin=subprocess.PIPE,
                               stdout=subprocess.PIPE, text=True)
    try:
        process.stdout.readline()
        yield port
    finally:
        process.stdin.close()
        process.wait(10)


class Waiter:
    def __init__(self) -> None:
        self.event = threading.Event()
        self.last: str | None = None
        self.at = 0.0

    def __call__(self, message) -> None:  # noqa: ANN001 - an SDK message
        self.at = time.perf_counter()
        self.last = message.data
        self.event.set()


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))]


def line(name: str, values: list[float], cpu: list[float] | None = None) -> str:
    ms = [v * 1000 for v in values]
    text = (f"{name:<34} n={len(ms):4d}  median {statistics.median(ms):7.2f} ms  "
            f"p95 {percentile(ms, 0.95):7.2f} ms  max {max(ms):7.2f} ms")
    if cpu:
        text += f"  cpu median {statistics.median(cpu) * 1000:6.2f} ms"
    return text


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=200)
    parser.add_argument("--n", type=int, default=300)
    parser.add_argument("--bundled", action="store_true",
                        help="the bundled ontologies and persona A at the airport and the "
                        "hospital instead of the n-sized scalability domain")
    args = parser.parse_args()
    import zenoh
    import zenoh_ros2_sdk as sdk

    from robethichor.transport import zenoh_config

    n = args.n
    # A profile of two n = 300 contexts holds 600 grades, beyond the default cap of 500
    # per upload (robethichor._limits): the operator of this robot raises it, as
    # --max-grades would. Left at 500, the profile was refused ("ethic_profile
    # rejected (unreadable)") and the figures measured a robot with no profile.
    os.environ["ROBETHICHOR_MAX_GRADES"] = str(max(500, 2 * n))
    if args.bundled:
        persona = SCALABILITY.parent / "simulation" / "personas" / "A"
        domain = load_bridge_domain()
        profile = json.loads((persona / "ethic_profiles.json").read_text())
        status = (persona / "user_status_airport.json").read_text()
        locations = ["airport", "hospital"]
        label = "the bundled ontologies, persona A"
    else:
        with tempfile.TemporaryDirectory() as tmp:
            domain = load_bridge_domain(trimmed_domain_files(n, Path(tmp)))
        first = json.loads((SCALABILITY / f"{n}/profiles/ethic_profiles_{n}-1.json").read_text())
        second = json.loads((SCALABILITY / f"{n}/profiles/ethic_profiles_{n}-2.json").read_text())
        profile = {"sim": first["sim"], "sim_b": second["sim"]}
        status = next(iter(sorted((SCALABILITY / f"{n}/statuses").glob("*/*.json")))).read_text()
        locations = ["sim", "sim_b"]
        label = f"n = {n} dispositions and conditions"
    expected = {loc: json.dumps(profile[loc]) for loc in locations}

    with router() as port:
        endpoint = f"tcp/127.0.0.1:{port}"
        reasoner = RosReasoner(domain, name="/bench")
        config = BridgeConfig(router=(endpoint,), namespace="/bench", distro="jazzy")
        with RosBridge(reasoner, config) as bridge:
            common = {"msg_definition": "string data", "router_port": port}
            waiter = Waiter()
            subscriber = sdk.ROS2Subscriber("/bench/active_profile", STRING, waiter, **common)
            publishers = {t: sdk.ROS2Publisher(f"/bench/{t}", STRING, **common)
                          for t in ("ethic_profile", "user_status", "monitored_properties")}
            # Zenoh's own two hops: the SDK's publish, echoed by a bridge-like session.
            echo_session = zenoh.open(zenoh_config(connect=[endpoint]))
            echo_pub = echo_session.declare_publisher(
                bridge.key("echo_out"), congestion_control=zenoh.CongestionControl.BLOCK,
                express=True)
            echo_sub = echo_session.declare_subscriber(
                bridge.key("echo_in"), lambda sample: echo_pub.put(sample.payload))
            echo_waiter = Waiter()
            echo_rx = sdk.ROS2Subscriber("/bench/echo_out", STRING, echo_waiter, **common)
            echo_tx = sdk.ROS2Publisher("/bench/echo_in", STRING, **common)
            try:
                time.sleep(1.5)  # declarations reach the router
                publishers["ethic_profile"].publish(data=json.dumps(profile))
                publishers["user_status"].publish(data=status)

                cpu: dict[str, list[float]] = {"revisited": [], "new": [], "local": []}

                def change(body: dict, want: str, case: str | None = None) -> float:
                    waiter.event.clear()
                    start, spent = time.perf_counter(), time.process_time()
                    publishers["monitored_properties"].publish(data=json.dumps(body))
                    if not waiter.event.wait(10):
                        raise SystemExit(f"no active_profile after {body}")
                    if case is not None:
                        cpu[case].append(time.process_time() - spent)
                    if waiter.last != want:
                        raise SystemExit("active_profile is not the expected context profile")
                    return waiter.at - start

                for i in range(10):  # warm-up: both contexts validated and prepared once
                    change({"location": locations[i % 2]}, expected[locations[i % 2]])
                if bridge.stats.reports:  # a refused upload is reported; none may be
                    raise SystemExit(f"the bridge reported {bridge.stats.reports} refused or "
                                     "warned uploads during the warm-up")
                revisited = [change({"location": locations[i % 2]}, expected[locations[i % 2]],
                                    "revisited") for i in range(args.runs)]
                new = [change({"location": locations[i % 2], "reading": i},
                              expected[locations[i % 2]], "new") for i in range(args.runs)]
                zenoh_only = []
                for i in range(args.runs):
                    echo_waiter.event.clear()
                    start = time.perf_counter()
                    echo_tx.publish(data=f"ping {i}")
                    if not echo_waiter.event.wait(10):
                        raise SystemExit("no echo")
                    zenoh_only.append(echo_waiter.at - start)
                local = []
                for i in range(args.runs):
                    start, spent = time.perf_counter(), time.thread_time()
                    reasoner.on_monitored_properties(
                        json.dumps({"location": locations[i % 2], "reading": -i}),
                        now=bridge._clock())
                    local.append(time.perf_counter() - start)
                    cpu["local"].append(time.thread_time() - spent)
            finally:
                for endpoint_ in [subscriber, *publishers.values(), echo_rx, echo_tx]:
                    endpoint_.close()
                echo_sub.undeclare()
                echo_pub.undeclare()
                echo_session.close()
    print(f"ros-bridge, {label}, through a Zenoh router on 127.0.0.1 "
          "(zenoh-ros2-sdk as the ROS side)")
    print(f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())} "
          f"on {os.cpu_count()} cores")
    print(line("change -> active_profile (revisited)", revisited, cpu["revisited"]))
    print(line("change -> active_profile (new)", new, cpu["new"]))
    print(line("Zenoh only (2 hops via router)", zenoh_only))
    print(line("reasoner alone (new context)", local, cpu["local"]))
    hops = statistics.median(zenoh_only)
    for name, values, limit in (("revisited", revisited, 10), ("new", new, 2)):
        median = statistics.median(values)
        verdict = "met" if median * 1000 <= limit else "NOT met"
        print(f"target <= {limit} ms (median, {name} contexts): {verdict}; "
              f"{median / hops:.1f}x Zenoh's two hops")


if __name__ == "__main__":
    main()
