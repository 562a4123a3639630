"""The end-of-session rule (robethichor.transport._decision.decide), over every input.

The session guarantees decide's inputs (an ACCEPT counts only under the
peer's MAC; both sides hold the same arrival pair or one holds none); given
those, at most one of two robots may PROCEED, whatever each side's engine
outcome, end reason, authentication and arrival knowledge. Checked here over
every combination the engine can produce, with ties in arrival time.
"""

from __future__ import annotations

import itertools

from robethichor.negotiation import Decision, Outcome
from robethichor.transport._decision import decide
from robethichor.transport._session_types import EndReason

# What the two engines can end with together: a winner only opposite a loser (it
# declares WINNER on receiving the loser's ACCEPT); a loser's peer may not have
# received that ACCEPT yet (None); no agreement on both, or on one side only.
PAIRS = [(Outcome.WINNER, Outcome.LOSER), (Outcome.LOSER, None), (None, None),
         (Outcome.NO_AGREEMENT, Outcome.NO_AGREEMENT), (Outcome.NO_AGREEMENT, None)]
ENDS = {Outcome.WINNER: [EndReason.AGREEMENT], Outcome.LOSER: [EndReason.AGREEMENT],
        Outcome.NO_AGREEMENT: [EndReason.NO_AGREEMENT],
        None: [EndReason.TIMEOUT, EndReason.DEADLINE, EndReason.PEER_LOST, EndReason.REFUSED]}


def test_at_most_one_of_two_robots_proceeds_over_every_consistent_ending():
    cases = 0
    for first, second in PAIRS:
        for outcomes in ((first, second), (second, first)):
            for arrivals in ((1.0, 2.0), (2.0, 1.0), (1.0, 1.0)):
                for held in itertools.product((True, False), repeat=2):
                    for auth in itertools.product((True, False), repeat=2):
                        for reasons in itertools.product(ENDS[outcomes[0]], ENDS[outcomes[1]]):
                            a = decide(me="A", peer="B", outcome=outcomes[0], reason=reasons[0],
                                       authenticated=auth[0],
                                       bounds=arrivals if held[0] else None)
                            b = decide(me="B", peer="A", outcome=outcomes[1], reason=reasons[1],
                                       authenticated=auth[1],
                                       bounds=arrivals[::-1] if held[1] else None)
                            cases += 1
                            assert not (a[0] is b[0] is Decision.PROCEED), (
                                outcomes, reasons, arrivals, held, auth)
    assert cases > 1000


def test_proceed_needs_an_authenticated_win_or_the_first_come_pair():
    win = decide(me="A", peer="B", outcome=Outcome.WINNER, reason=EndReason.AGREEMENT,
                 authenticated=True, bounds=(5.0, 1.0))
    assert win == (Decision.PROCEED, False, "B")  # the win, though B came first
    forged = decide(me="A", peer="B", outcome=Outcome.WINNER, reason=EndReason.AGREEMENT,
                    authenticated=False, bounds=None)
    assert forged[0] is Decision.WAIT and forged[1]  # an unauthenticated "win" is no win
    for reason in (EndReason.TIMEOUT, EndReason.PEER_LOST, EndReason.NO_AGREEMENT):
        assert decide(me="A", peer="B", outcome=None, reason=reason, authenticated=True,
                      bounds=(1.0, 2.0)) == (Decision.PROCEED, True, "A")
        assert decide(me="A", peer="B", outcome=None, reason=reason, authenticated=True,
                      bounds=None) == (Decision.WAIT, True, None)
    refused = decide(me="A", peer="B", outcome=None, reason=EndReason.REFUSED,
                     authenticated=True, bounds=(1.0, 2.0))
    assert refused == (Decision.WAIT, False, None)
    # a tie in arrival: the smaller name
    assert decide(me="B", peer="A", outcome=None, reason=EndReason.TIMEOUT,
                  authenticated=True, bounds=(1.0, 1.0))[0] is Decision.WAIT
