"""A RobEthiChor-ROS robot's negotiation side, re-implemented from its source, for the tests.

Written from RobEthiChor-ROS's Negotiation Manager (``negotiation_engine.py``,
``offer_generator.py``, ``utility_function.py``; Apache-2.0): the same blocking
engine with threading events and timeouts, the same offers (the first i true
conditions of the user status, in its key order), the same utility (for each
task of the offer, each disposition it implicates, each condition of the
offer that activates it: the active profile's grade), fed from the paper's
JSON files as the ROS robot is (``active_profile`` = ``profile[location]``).
It talks through a ``publish`` callable and is fed every message seen on
``/negotiation_msgs`` through ``receive``, its own included, as on the topic.

Checked against the source line by line; it differs only where a test needs
it, the source cannot run, or the source races:

* the dice is an argument of ``negotiate`` (the source draws
  ``random.randint(1, 100000)``), so a test picks the starter;
* with no dice before ``dice_timeout`` it returns ``("winner", 0)``; the
  source returns the bare string ``"winner"``, which its service callback
  then fails to unpack into ``outcome, rounds``;
* the user status comes from the JSON file rather than the
  ``user_status_service`` (the same dictionary, in the same key order);
* a rejected offer is forgotten *before* the reject is sent. The source
  (``receiver_negotiation``) sends the reject, then sets ``opponent_offer =
  None``: when the opponent has quit, the other side answers a reject with
  its next offer at once, and an offer that lands between those two lines is
  lost. The source then finds the offer event set but no offer, and ends as
  "winner" while the other side waits for a decision. Under load this
  happened in the suite (airport D-J: the ROS side "winner" at round 14, ours
  timed out and waited). The race is the source's, and our side's answer to it
  is safe: it never proceeds on a timeout. The published runs it would hide
  are what this peer exists to check, so here the two lines are swapped;
* a sender with no offer left ends with "no-agreement" when it has *seen*
  the opponent's quit in a receiver turn (``quit_seen``). The source tests
  ``opponent_quitted``, which the topic callback sets the moment a quit
  lands: a sender that has just rejected the opponent's last offer sends
  its reject, and if the opponent's quit (its answer to that reject) lands
  before the next line runs, the source ends at that round instead of the
  next one. Under load this happened in the suite (airport, ours J against
  its A, A starting: the ROS side "no-agreement" at round 11, ours at 12,
  the published runs 12). In every schedule without that overlap the two
  flags are equal at this line, so the published runs are unchanged.

Everything else is the source's: a message is taken whether or not a
negotiation runs (a dice seen while idle is the next one's opponent), the
first dice seen fixes the opponent, any timeout after it ends as "winner",
the receiver's ``opponent_quit_seen`` check, round counting, and offers
popped from the end of the reversed list.
"""

from __future__ import annotations

import json
import threading
import uuid
from collections.abc import Callable, Mapping, Sequence


class RosPeer:
    def __init__(
        self,
        *,
        publish: Callable[[str], None],
        implications: Mapping[str, Sequence[str]],
        activations: Mapping[str, Sequence[str]],
        active_profile: Mapping[str, int],
        user_status: Mapping[str, bool],
        dice_timeout: float = 50.0,
        timeout: float = 5.0,
    ) -> None:
        self.publish = publish
        self.implications = implications
        self.activations = activations
        self.impacts = active_profile
        self.status = user_status
        self.dice_timeout = dice_timeout
        self.timeout = timeout
        self._reset()

    def _reset(self) -> None:
        self.dice_event = threading.Event()
        self.offer_event = threading.Event()
        self.decision_event = threading.Event()
        self.my_id = str(uuid.uuid4())
        self.opponent_id: str | None = None
        self.my_dice = 0
        self.opponent_dice = 0
        self.quitted = False
        self.quit_seen = False
        self.opponent_offer: tuple[list[str], list[str]] | None = None
        self.opponent_quitted = False
        self.opponent_decision: str | None = None
        self.rounds = 0

    # -- the topic callback ----------------------------------------------------------

    def receive(self, text: str) -> None:
        message = json.loads(text)
        sender, key, content = message["id"], message["key"], message["content"]
        if sender == self.my_id:
            return
        if self.opponent_id is None and self.opponent_dice == 0 and key == "dice":
            self.opponent_dice = content
            self.opponent_id = sender
            self.dice_event.set()
        if sender == self.opponent_id:
            if key == "offer":
                self.opponent_offer = (content["task"], content["conditions"])
                self.offer_event.set()
            elif key == "quit":
                self.opponent_quitted = True
                self.offer_event.set()
            elif key == "decision":
                self.opponent_decision = content
                self.decision_event.set()

    def _send(self, key: str, content: object) -> None:
        self.publish(json.dumps({"id": self.my_id, "key": key, "content": content}))

    # -- offers and utility ------------------------------------------------------------

    def _offers(self, tasks: list[str]) -> list[tuple[list[str], list[str]]]:
        offers, held = [], []
        for condition, value in self.status.items():
            if value:
                held.append(condition)
                offers.append((tasks, held.copy()))
        self.max_offer = offers[-1]
        offers.reverse()
        return offers

    def _value(self, offer: tuple[list[str], list[str]]) -> int:
        value = 0
        for task in offer[0]:
            for disposition in self.implications.get(task, ()):
                for condition in offer[1]:
                    if disposition in self.activations.get(condition, ()) \
                            and disposition in self.impacts:
                        value += self.impacts[disposition]
        return value

    # -- the engine ---------------------------------------------------------------------

    def negotiate(self, tasks: list[str], dice: int) -> tuple[str, int]:
        self.offers = self._offers(tasks)
        self.my_dice = dice
        self._send("dice", self.my_dice)
        self.dice_event.wait(self.dice_timeout)
        if self.opponent_dice == 0:
            return "winner", 0
        if self.my_dice > self.opponent_dice:
            result = self._sender()
        else:
            result = self._receiver()
        rounds = self.rounds
        self._reset()
        return result, rounds

    def _sender(self) -> str:
        self.rounds += 1
        if not self.offers:
            if not self.quitted:
                self.quitted = True
                self._send("quit", True)
            if self.quit_seen:  # the source reads opponent_quitted here (see above)
                return "no-agreement"
            return self._receiver()
        offer = self.offers.pop()
        self._send("offer", {"task": offer[0], "conditions": offer[1]})
        self.decision_event.wait(self.timeout)
        self.decision_event.clear()
        if self.opponent_decision is None:
            return "winner"
        if self.opponent_decision == "accept":
            return "winner"
        self.opponent_decision = None
        return self._receiver()

    def _receiver(self) -> str:
        self.rounds += 1
        if self.quit_seen:
            return self._sender()
        self.offer_event.wait(timeout=self.timeout)
        self.offer_event.clear()
        if self.opponent_offer is None and not self.opponent_quitted:
            return "winner"
        if self.opponent_quitted:
            self.quit_seen = True
            if self.quitted:
                return "no-agreement"
            return self._sender()
        if self._value(self.opponent_offer) - self._value(self.max_offer) > 0:
            self._send("decision", "accept")
            return "loser"
        self.opponent_offer = None  # the source clears after the reject (see above)
        self._send("decision", "reject")
        return self._sender()
