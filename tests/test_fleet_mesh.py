"""Fleets over a mesh of routers with the site's ACL: what crosses, and what must not.

Two routers linked into a mesh, both with the user/password file and the
``fleet_acl`` block (default deny; the routers' links recognised by their Zenoh
ids), and two agents, one on each router: their bilateral session crosses
the mesh turn by turn.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from agent_support import free_port

from robethichor.transport import Identity, new_identity

pytestmark = [pytest.mark.network]

ROUTER_IDS = ["a0" * 16, "a1" * 16, "a2" * 16]


def password(user: str) -> str:
    return f"pw-{user}"


def credentials(user: str) -> dict[str, object]:
    return {"transport/auth/usrpwd/user": user,
            "transport/auth/usrpwd/password": password(user),
            "scouting/gossip/enabled": False}  # only routed links, where the ACL applies


def test_two_robots_on_two_acl_routers_negotiate_every_turn(tmp_path):
    """The ACL lets sessions through a mesh: each robot learns its peer's subscriptions.

    Without ``{name}:matching`` a Zenoh client's declared publisher never sent
    a turn after the HELLO (it knew no subscriber), and without the routers'
    ids the link between two routers carried nothing: the pair timed out.
    """
    from rounds_support import persona_documents

    from robethichor.agent import AgentHost, DocumentKind, HostedRobot
    from robethichor.fleet import fleet_acl, open_router
    from robethichor.ontology import load_domain
    from robethichor.transport import TrustStore

    with pytest.raises(ValueError, match="Zenoh id"):
        fleet_acl({"bot-a": ["lift-1"]}, routers=["not-hex"])
    names = ["bot-a", "bot-b"]
    trust = tmp_path / "trust"
    trust.mkdir()
    for name in names:
        _, public = new_identity(name, tmp_path / "keys")
        shutil.copy(public, trust / public.name)
    users = tmp_path / "users.txt"
    users.write_text("".join(f"{u}:{password(u)}\n" for u in [*names, "rt-1"]))
    acl = fleet_acl({n: ["lift-1"] for n in names}, routers=ROUTER_IDS[:2])
    endpoints = [f"tcp/127.0.0.1:{free_port()}" for _ in range(2)]
    routers = [open_router([endpoints[0]], access_control=acl, users_file=str(users),
                           zenoh_options={"id": ROUTER_IDS[0]})]
    try:
        routers.append(open_router([endpoints[1]], connect=[endpoints[0]], access_control=acl,
                                   users_file=str(users),
                                   zenoh_options={"id": ROUTER_IDS[1], **credentials("rt-1")}))
        robots = [HostedRobot(name=name, identity=Identity.load(tmp_path / "keys" / f"{name}.key",
                                                                 name=name),
                              documents=tuple((DocumentKind(kind), Path(path)) for kind, path
                                              in persona_documents(letter).items()),
                              zenoh={**credentials(name), "connect/endpoints": [endpoint]})
                  for name, letter, endpoint in zip(names, "AB", endpoints, strict=True)]
        host = AgentHost(robots, domain=load_domain(None), trust=TrustStore.load(trust),
                         connect=endpoints[:1], timeout=10.0)
        try:
            host.configure()
            record = host.agents["bot-a"].negotiation_manager.negotiate("bot-b", timeout=10.0)
        finally:
            host.close()
    finally:
        for router in routers:
            router.close()
    assert record.authenticated and record.outcome is not None, record.reason
    assert record.rounds > 1
