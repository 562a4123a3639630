"""``fleet-acl`` on a real router: a robot speaks, and shows presence, only in its own name.

A ``robethichor router`` subprocess with user/password authentication and the
block ``fleet_acl`` writes; robots and the lift's controller are Zenoh clients
with valid credentials. Robot B is the attacker: it holds valid router
credentials and tries to appear as A (liveliness tokens in A's name, at the
agents' keys, at the resource and at the older rounds' keys) and to speak to
the lift as A. Nobody sees any of it, nor the tokens B declares in its own
name at keys the design no longer uses (the resource's presence keys, the
older rounds' keys), while B's own agent token and requests get through (so
the test is not passing on a dead network).
"""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import zenoh
from agent_support import first_line, free_port

from robethichor.fleet import ResourceNode, client_config, fleet_acl
from robethichor.negotiation import GrantConfig, Request
from robethichor.transport import (
    Identity,
    TrustStore,
    new_identity,
    resource_alive_key,
    resource_inbox,
    seal,
)

pytestmark = [pytest.mark.network, pytest.mark.slow]

ROBOTS = ("A", "B", "C")


def _credentials(user: str) -> dict[str, str]:
    return {"transport/auth/usrpwd/user": user, "transport/auth/usrpwd/password": f"pw-{user}"}


def test_the_acl_lets_each_robot_use_only_its_own_keys() -> None:
    acl = fleet_acl({n: ["lift"] for n in ROBOTS})
    robot_rules = {r["id"]: r for r in acl["rules"]}
    # the flaw of issue 17: a broad watch rule that also allowed declaring tokens
    for name in ROBOTS:
        for rule_id, rule in robot_rules.items():
            if rule_id.startswith(f"{name}:") and "liveliness_token" in rule["messages"] \
                    and "ingress" in rule["flows"]:
                assert all(name in key.split("/") for key in rule["key_exprs"]), rule
            if rule_id.startswith(f"{name}:") and "put" in rule["messages"] \
                    and "ingress" in rule["flows"]:
                inboxes = [k for k in rule["key_exprs"] if "/in/" in k]
                assert inboxes == [f"robethichor/resource/lift/in/{name}"], rule
        # the one token a robot declares is its agent's (none at the resource, none of
        # the older rounds' keys, which no part of the design uses any more)
        assert robot_rules[f"{name}:token"]["key_exprs"] == [f"robethichor/alive/{name}"]
    assert not [k for r in acl["rules"] for k in r["key_exprs"]
                if k.startswith("robethichor/fleet/")]
    with pytest.raises(ValueError, match="overlap"):
        fleet_acl({"lift": ["lift"]})


def test_a_forged_liveliness_token_is_invisible_on_a_real_router(tmp_path: Path) -> None:
    keys, trust = tmp_path / "keys", tmp_path / "trust"
    trust.mkdir()
    for name in (*ROBOTS, "lift"):
        _, pub = new_identity(name, keys)
        (trust / pub.name).write_bytes(pub.read_bytes())
    (tmp_path / "acl.json").write_text(json.dumps(fleet_acl({n: ["lift"] for n in ROBOTS})))
    (tmp_path / "users.txt").write_text("".join(f"{n}:pw-{n}\n" for n in (*ROBOTS, "lift")))
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = subprocess.Popen(
        [sys.executable, "-m", "robethichor", "router", "--listen", endpoint,
         "--users", str(tmp_path / "users.txt"), "--acl", str(tmp_path / "acl.json")],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    sessions: list[zenoh.Session] = []
    entities: list[object] = []
    seen: set[str] = set()
    changed = threading.Condition()

    def client(user: str) -> zenoh.Session:
        session = zenoh.open(client_config([endpoint], zenoh_options=_credentials(user)))
        sessions.append(session)
        return session

    def saw(sample: zenoh.Sample) -> None:
        with changed:
            seen.add(str(sample.key_expr))
            changed.notify_all()

    def wait_for(key: str) -> None:
        with changed:
            assert changed.wait_for(lambda: key in seen, timeout=15), (key, seen)

    forged = ["robethichor/alive/A", resource_alive_key("lift", "A"),
              resource_alive_key("lift", "lift"),
              "robethichor/fleet/lift/alive/r1/0123456789abcdef/A/open",
              # in B's own name, but at keys no part of the design declares (stale rules)
              resource_alive_key("lift", "B"), "robethichor/fleet/lift/alive/r1/0123456789abcdef/B"]
    node = None
    try:
        assert "router listening" in first_line(router, what="the router")
        b, c = client("B"), client("C")
        # B's forged tokens exist before C looks (history) and after (live declarations)
        for key in forged[:2]:
            entities.append(b.liveliness().declare_token(key))
        for key in ("robethichor/alive/*", "robethichor/resource/lift/alive/*",
                    "robethichor/fleet/lift/alive/**"):
            entities.append(c.liveliness().declare_subscriber(key, saw, history=True))
        for key in forged[2:]:
            entities.append(b.liveliness().declare_token(key))
        own = ["robethichor/alive/B"]
        for key in own:  # declared after the forged ones, on the same link
            entities.append(b.liveliness().declare_token(key))
        for key in own:
            wait_for(key)
        replies = [str(r.ok.key_expr) for r in c.liveliness().get("robethichor/**", timeout=5)
                   if r.ok is not None]
        assert set(own) <= set(replies)
        assert not set(forged) & (seen | set(replies)), "a forged token was visible"

        # speaking to the lift as A: B's put on A's inbox never reaches the controller
        lift = ResourceNode("lift", Identity.load(keys / "lift.key", name="lift"),
                            TrustStore.load(trust), [endpoint],
                            config=GrantConfig(window=0.1, lease=1.0),
                            zenoh_options=_credentials("lift"))
        node = lift.start()
        key_a = Identity.load(keys / "A.key", name="A")  # even with A's key (stolen)
        key_b = Identity.load(keys / "B.key", name="B")
        deadline = time.monotonic() + 15
        seq = time.time_ns() // 1000
        while "B" not in node.controller.last_seq:
            assert time.monotonic() < deadline, "B's own request never reached the lift"
            seq += 1
            b.put(resource_inbox("lift", "A"), seal(Request("lift", "A", seq), key_a))
            b.put(resource_inbox("lift", "B"), seal(Request("lift", "B", seq), key_b))
            time.sleep(0.05)
        assert "A" not in node.controller.last_seq, "B spoke to the lift on A's key"
    finally:
        if node is not None:
            node.close()
        for session in sessions:
            session.close()
        router.terminate()
        router.wait(timeout=10)
