"""In-memory transport: two negotiators in one process, passing messages in a loop.

``run_pair`` is the fast path ``negotiate`` uses (experiments, tests).
``InMemoryChannel`` is a tiny FIFO with an optional ``tamper`` hook that may
drop, duplicate, reorder or alter messages in flight; ``run_channel`` drives
two negotiators through it and, like the session layer, delivers a message
only if the recipient ``expects`` it, so fault-injection tests can check that
faults never corrupt a negotiator's state.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterable

from ._messages import Message
from ._protocol import Negotiator, ProtocolError

__all__ = ["InMemoryChannel", "Tamper", "run_channel", "run_pair"]

# tamper(recipient index 0|1, message) -> the messages actually put in flight
Tamper = Callable[[int, Message], Iterable[Message]]


def run_pair(first: Negotiator, second: Negotiator, *, starter: int) -> int:
    """Run ``first`` (party 1) against ``second`` (party 2) to the end; return the turns taken.

    ``starter`` is 1 or 2; that machine must have been built with
    ``starts=True`` and the other with ``starts=False``.
    """
    if starter == 1:
        sender, receiver = first, second
    elif starter == 2:
        sender, receiver = second, first
    else:
        raise ValueError(f"starter must be 1 or 2, got {starter!r}")
    message: Message | None = sender.start()
    to_receiver, to_sender = receiver.receive, sender.receive
    while message is not None:
        message = to_receiver(message)
        if message is None:
            break
        message = to_sender(message)
    return first.rounds


class InMemoryChannel:
    """A FIFO of (recipient, message) pairs with an optional ``tamper`` hook.

    Without ``tamper`` every message arrives once, in order. ``tamper`` sees each
    message as it is sent and returns what is put in flight instead (nothing to
    drop it, twice to duplicate it, a changed copy to corrupt it).
    """

    __slots__ = ("_queue", "_tamper", "delivered", "dropped")

    def __init__(self, *, tamper: Tamper | None = None) -> None:
        self._queue: deque[tuple[int, Message]] = deque()
        self._tamper = tamper
        self.delivered = 0
        self.dropped = 0

    def send(self, recipient: int, message: Message) -> None:
        if self._tamper is None:
            self._queue.append((recipient, message))
        else:
            for item in self._tamper(recipient, message):
                self._queue.append((recipient, item))

    def receive(self) -> tuple[int, Message] | None:
        """The next (recipient, message) in flight, or ``None`` when nothing is."""
        return self._queue.popleft() if self._queue else None

    def __len__(self) -> int:
        return len(self._queue)


def run_channel(
    first: Negotiator,
    second: Negotiator,
    *,
    starter: int,
    channel: InMemoryChannel | None = None,
    max_messages: int = 100_000,
) -> InMemoryChannel:
    """Run both machines through ``channel`` until nothing is in flight.

    A message the recipient does not ``expect`` (out of turn, duplicated,
    malformed) is counted in ``channel.dropped`` and discarded without touching
    its state. If the channel loses a message the exchange stalls, and the
    machines are left unfinished: deciding on a timeout is the session layer's
    job. ``max_messages`` bounds a tamper hook that keeps producing messages.
    """
    if starter not in (1, 2):
        raise ValueError(f"starter must be 1 or 2, got {starter!r}")
    channel = InMemoryChannel() if channel is None else channel
    machines = (first, second)
    channel.send(2 - starter, machines[starter - 1].start())  # recipient index 0|1
    for _ in range(max_messages):
        item = channel.receive()
        if item is None:
            break
        recipient, message = item
        machine = machines[recipient]
        if not machine.expects(message):
            channel.dropped += 1
            continue
        try:
            reply = machine.receive(message)
        except ProtocolError:  # e.g. a term disclosed twice: refused, state unchanged
            channel.dropped += 1
            continue
        channel.delivered += 1
        if reply is not None:
            channel.send(1 - recipient, reply)
    return channel
