"""Helpers for the ROS bridge tests: a real Zenoh router, and the ROS side played by zenoh-ros2-sdk.

The router is eclipse-zenoh itself in router mode, in a subprocess of its
own, listening on 127.0.0.1 at a kernel-chosen free port (``zenohd`` is not
needed). zenoh-ros2-sdk is an independent implementation of rmw_zenoh's
conventions; it cannot download message definitions here, so every endpoint
is given its definition explicitly, and it computes the type hashes from them
itself. Its session is a process-wide singleton bound to one router, so the
tests of a module share one router.
"""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

from agent_support import READY_S, free_port, wait_for

ROUTER_SCRIPT = """
import sys, zenoh
config = zenoh.Config()
config.insert_json5("mode", '"router"')
config.insert_json5("listen/endpoints", '["tcp/127.0.0.1:%d"]')
config.insert_json5("scouting/multicast/enabled", "false")
session = zenoh.open(config)
print("ready", flush=True)
sys.stdin.read()
session.close()
"""

STRING_DEFINITION = "string data"
#: rosidl gives an empty request its one placeholder member; the SDK wants it spelt out.
EMPTY_REQUEST = "uint8 structure_needs_at_least_one_member"
USER_STATUS_RESPONSE = "string data"
USER_STATUS_SERVICE = "robethichor_interfaces/srv/UserStatusService"


@contextlib.contextmanager
def zenoh_router(timeout: float = READY_S) -> Iterator[int]:
    """A Zenoh router on 127.0.0.1 for the ``with`` block; yields its port.

    Its first line on stdout says it listens; if that does not come within the
    suite's ready bound, the error ends with what it wrote on stderr.
    """
    port = free_port()
    errors = tempfile.TemporaryFile()  # noqa: SIM115 - closed in finally
    process = subprocess.Popen(
        [sys.executable, "-c", ROUTER_SCRIPT % port],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=errors, text=True,
        env={**os.environ, "RUST_LOG": "error"},
    )
    try:
        ready = threading.Event()
        threading.Thread(target=lambda: (process.stdout.readline(), ready.set()),
                         daemon=True).start()
        if not ready.wait(timeout) or process.poll() is not None:
            errors.seek(0)
            tail = errors.read()[-2000:].decode("utf-8", "replace")
            raise RuntimeError(f"the Zenoh router did not start in {timeout:g} s "
                               f"(exit code {process.poll()}); its stderr ends with:\n{tail}")
        yield port
    finally:
        errors.close()
        with contextlib.suppress(Exception):
            process.stdin.close()
        try:
            process.wait(5)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(5)


class Inbox:
    """Messages received on one topic, with a bounded wait for one that satisfies a test."""

    def __init__(self) -> None:
        self.messages: list[str] = []
        self._cond = threading.Condition()

    def __call__(self, message: Any) -> None:
        with self._cond:
            self.messages.append(message.data)
            self._cond.notify_all()

    @property
    def last(self) -> str | None:
        with self._cond:
            return self.messages[-1] if self.messages else None

    def wait(self, predicate: Callable[[list[str]], bool], *, timeout: float, what: str) -> None:
        end = time.monotonic() + timeout
        with self._cond:
            while not predicate(self.messages):
                left = end - time.monotonic()
                if left <= 0:
                    raise AssertionError(f"timed out waiting for {what}; got {self.messages[-3:]}")
                self._cond.wait(left)


class GraphTokens:
    """The ROS graph's liveliness tokens as they reach one Zenoh session (the SDK's).

    A node declares its subscriber before its token, and the router forwards
    declarations in order: once a node's subscription token is here, a message
    this session publishes on that topic reaches the node. Zenoh drops a put that
    matches no subscriber it knows of, so waiting for discovery alone (or a fixed
    sleep) could lose the first message. Token keys are
    ``@ros2_lv/<domain>/<zid>/<node>/<entity>/<kind>/<enclave>/<namespace>/...``.
    """

    def __init__(self, session: Any) -> None:
        import zenoh

        self._kind_put = zenoh.SampleKind.PUT
        self._keys: set[str] = set()
        self._lock = threading.Lock()
        self._sub = session.liveliness().declare_subscriber("@ros2_lv/**", self._on,
                                                             history=True)

    def _on(self, sample: Any) -> None:
        if sample.kind == self._kind_put:
            with self._lock:
                self._keys.add(str(sample.key_expr))

    def subscribed(self, namespace: str, topic: str) -> bool:
        """Whether a node of ``namespace`` subscribing ``topic`` is known here."""
        mangled_ns, mangled_topic = namespace.replace("/", "%"), topic.replace("/", "%")
        with self._lock:
            return any(parts[5] == "MS" and parts[7] == mangled_ns and parts[9] == mangled_topic
                       for key in self._keys if len(parts := key.split("/")) > 9)

    def wait_subscribed(self, namespace: str, topic: str) -> None:
        wait_for(lambda: self.subscribed(namespace, topic), timeout=READY_S,
                 what=f"this session to know {namespace}'s subscription of {topic}")

    def close(self) -> None:
        self._sub.undeclare()


def wait_until(predicate: Callable[[], Any], *, timeout: float, what: str,
               every: float = 0.05) -> Any:
    return wait_for(predicate, timeout=timeout, what=what, every=every)


def close_sdk_session() -> None:
    """Close zenoh-ros2-sdk's one process-wide session (call it with the router's end).

    The SDK keeps that session in a class attribute; left open, the next module's
    router would inherit a session connected to a port that no longer listens.
    """
    import zenoh_ros2_sdk as sdk

    instance = sdk.ZenohSession._instance
    if instance is not None:
        instance.session.close()
        sdk.ZenohSession._instance = None
