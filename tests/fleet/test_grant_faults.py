"""Fault injection for the resource grants: 10,000 seeded sans-I/O runs over k = 2..8.

The harness (tests/grant_sim.py) drives the package's pure ``ResourceController``
and ``Lessee`` through crashes and restarts of robots and of the resource,
loss, duplication and reordering, clock skew within ``rho < margin / (2 lease)``,
a trusted robot that forges and holds, replays, and two groups of robots that
never negotiate with each other. Its invariants are in its docstring; the
figures here are the ones docs/fleet.md quotes. Seeds in a loop (no
hypothesis): the same 10,000 runs every time, about 30 s of CPU.
"""

from __future__ import annotations

from collections import Counter

import grant_sim
import pytest
from grant_sim import CONFIG, MARGIN, RHO, Sim, Violation, bound

RUNS = 10_000


@pytest.mark.slow  # about 30 s of CPU
def test_ten_thousand_faulty_runs_never_give_two_holders_and_serve_everyone() -> None:
    assert RHO < MARGIN / (2 * CONFIG.lease)  # the skew bound the harness stays within
    per_k: Counter[int] = Counter()
    faults: Counter[str] = Counter()
    worst: dict[int, float] = {}
    for seed in range(RUNS):
        report = Sim(seed).run()  # raises Violation, naming the seed
        per_k[report.k] += 1
        worst[report.k] = max(worst.get(report.k, 0.0), report.worst_wait)
        faults["resource restarted"] += report.resource_restarts > 0
        faults["robot restarted"] += report.robot_restarts > 0
        faults["forgeries dropped"] += report.forged_dropped > 0
        faults["two groups"] += report.two_groups
        faults["malicious robot"] += report.byzantine
        faults["grants"] += report.grants
    assert sorted(per_k) == list(range(2, 9)) and min(per_k.values()) >= RUNS // 7
    # the faults really happened, in many runs each
    for kind in ("resource restarted", "robot restarted", "forgeries dropped", "two groups",
                 "malicious robot"):
        assert faults[kind] >= RUNS // 10, (kind, faults)
    for k, wait in worst.items():  # served within the stated bound (Sim checks each wait)
        assert wait <= bound(k), (k, wait)


@pytest.mark.parametrize("broken", ["no quiet after a restart", "no margin", "no signatures"])
def test_the_harness_catches_a_broken_controller_lessee_or_signature_check(
        broken: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """Each guarantee rests on one mechanism; remove it and some seed fails."""
    if broken == "no quiet after a restart":
        real = grant_sim.ResourceController

        def forgetful(*args: object, **kwargs: object) -> object:
            kwargs["quiet_until"] = None
            return real(*args, **kwargs)

        monkeypatch.setattr(grant_sim, "ResourceController", forgetful)
    elif broken == "no margin":
        monkeypatch.setattr(grant_sim, "MARGIN", 0.0)
    else:
        monkeypatch.setattr(Sim, "authentic", lambda self, statement, by: True)
    failed = None  # the first of 400 seeds that fails: one is all the test needs
    for seed in range(400):
        try:
            Sim(seed).run()
        except Violation:
            failed = seed
            break
    assert failed is not None
