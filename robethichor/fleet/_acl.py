"""The routers' access-control block for a site: each robot and resource uses only its own keys.

Zenoh routers enforce ACLs per authenticated subject (here: the user name
under Zenoh's user/password authentication; a TLS certificate's common name
works the same way with ``cert_common_names``). Everything not allowed is
denied. For robot N, allowed to use resources R:

* **under its own name only**: its liveliness token (``robethichor/alive/N``,
  the one an agent declares), replies, and its statements to a resource
  (``robethichor/resource/<R>/in/N``);
* its bilateral sessions: HELLOs to any agent and session messages to any
  agent (``robethichor/agents/*/hello``, ``robethichor/neg/*/*``; the key
  names the addressee, and the session MACs, not the ACL, say who spoke);
* the co-signing of outcomes after a session (docs/audit.md): putting only as the
  sender N (``robethichor/audit/*/N``), hearing only what is addressed to N
  (``robethichor/audit/N/*``);
* listening only to what is addressed to N or to everyone at R
  (``robethichor/agents/N/hello``, ``robethichor/neg/*/N``,
  ``robethichor/resource/<R>/out`` and ``.../out/N``), and watching, never
  declaring, the others' liveliness and the resources' (``.../<R>/alive/*``);
* learning of the subscribers on the keys it may put on: a Zenoh client's
  declared publisher sends only where it knows a subscriber, so a robot that
  is not told of its peer's subscription loses every session turn after the
  HELLO.

A resource R may put only on ``robethichor/resource/R/out/**``, listen only to
``robethichor/resource/R/in/*`` and declare only its own token.

The rule that matters most is the one that is *not* there: no robot may
declare a liveliness token on another's key. Zenoh's ACL allows a message if
any rule of the subject allows it, so a broad "watch" rule that also listed
``liveliness_token`` would cancel the narrow one (the forged-presence attack
of issue 17). Presence decides nothing anyway (docs/fleet.md): a grant needs
the resource's signature, an outcome the loser's.

Routers of a mesh (``robethichor router --connect``) forward everyone's
traffic to each other, so a link between two routers is allowed everything:
each router filters its own clients, and a message a client may not send never
leaves its first router. Zenoh names the far end of a link by the user name it
logged in with only on the side that accepted the link, so router links are
recognised by the routers' Zenoh ids (``routers``; each router's ``id`` is
fixed in its configuration). A client that claims a router's id is then
treated as a router: the ids are configuration, not secrets, so where that
matters link the routers over TLS and name their certificates instead
(docs/zenoh-security.md).

Nothing else: the keys of the older liveliness-admitted rounds
(``robethichor/fleet/...``) and a robot's token at a resource
(``robethichor/resource/<R>/alive/N``) went with that runtime; no part of
the current design declares them, so no robot may (issue 17).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from robethichor.transport import JsonValue

__all__ = ["fleet_acl"]

#: One rule, subject or policy of Zenoh's ``access_control`` block (JSON).
_Entry = dict[str, JsonValue]

_TOKEN_WATCH = ["declare_liveliness_subscriber", "liveliness_query"]


def _rule(rule_id: str, flow: str, messages: list[str], keys: list[str]) -> _Entry:
    return {"id": rule_id, "permission": "allow", "flows": [flow],
            "messages": list[JsonValue](messages), "key_exprs": list[JsonValue](keys)}


def _robot_rules(name: str, resources: list[str]) -> list[_Entry]:
    res = [f"robethichor/resource/{r}" for r in resources]
    own_tokens = [f"robethichor/alive/{name}"]
    watched = ["robethichor/alive/*", *(f"{r}/alive/*" for r in res)]
    heard = [f"robethichor/agents/{name}/hello", f"robethichor/neg/*/{name}",
             f"robethichor/audit/{name}/*",
             *(f"{r}/out" for r in res), *(f"{r}/out/{name}" for r in res)]
    said = ["robethichor/agents/*/hello", "robethichor/neg/*/*",
            f"robethichor/audit/*/{name}", *(f"{r}/in/{name}" for r in res)]
    return [
        _rule(f"{name}:put", "ingress", ["put"], said),
        _rule(f"{name}:subscribe", "ingress", ["declare_subscriber"], heard),
        _rule(f"{name}:token", "ingress", ["liveliness_token", "reply"], own_tokens),
        _rule(f"{name}:watch", "ingress", list(_TOKEN_WATCH), watched),
        _rule(f"{name}:see", "egress", ["liveliness_token", "reply"], watched),
        _rule(f"{name}:deliver", "egress", ["put"], heard),
        # who listens where N may put: a Zenoh client's declared publisher sends only
        # to subscribers it has been told of, so without this its session turns vanish
        _rule(f"{name}:matching", "egress", ["declare_subscriber"], said),
    ]


def _resource_rules(name: str) -> list[_Entry]:
    base = f"robethichor/resource/{name}"
    return [
        _rule(f"{name}:put", "ingress", ["put"], [f"{base}/out", f"{base}/out/*"]),
        _rule(f"{name}:subscribe", "ingress", ["declare_subscriber"], [f"{base}/in/*"]),
        _rule(f"{name}:token", "ingress", ["liveliness_token"], [f"{base}/alive/{name}"]),
        _rule(f"{name}:deliver", "egress", ["put"], [f"{base}/in/*"]),
        _rule(f"{name}:matching", "egress", ["declare_subscriber"],
              [f"{base}/out", f"{base}/out/*"]),
    ]


_ROUTER_MESSAGES = ["put", "delete", "declare_subscriber", "query", "declare_queryable",
                    "reply", "liveliness_token", "declare_liveliness_subscriber",
                    "liveliness_query"]


def _router_rules() -> list[_Entry]:
    return [{"id": "routers:forward", "permission": "allow", "flows": ["ingress", "egress"],
             "messages": list[JsonValue](_ROUTER_MESSAGES), "key_exprs": ["**"]}]


def fleet_acl(robots: Mapping[str, Iterable[str]],
              resources: Iterable[str] | None = None,
              routers: Iterable[str] = ()) -> dict[str, JsonValue]:
    """The ``access_control`` block for ``robots`` (name -> the resources it may use).

    ``resources`` are the names the resources' controllers authenticate with
    (``robethichor resource --name``); by default every resource a robot uses.
    A name may not be both a robot's and a resource's. ``routers`` are the
    Zenoh ids of the mesh's routers: links between them carry everything.
    """
    zids = sorted(set(routers))
    for zid in zids:
        if not (1 <= len(zid) <= 32 and all(c in "0123456789abcdef" for c in zid)):
            raise ValueError(f"a router's Zenoh id is 1 to 32 lower-case hex digits, "
                             f"got {zid!r}")
    used = {name: sorted(set(robots[name])) for name in robots}
    controllers = sorted(set(resources) if resources is not None
                         else {r for rs in used.values() for r in rs})
    clash = set(used) & set(controllers)
    if clash:
        raise ValueError(f"robot and resource names overlap: {', '.join(sorted(clash))}")
    rules: list[JsonValue] = []
    subjects: list[JsonValue] = []
    policies: list[JsonValue] = []
    for name, own in [*((n, _robot_rules(n, used[n])) for n in sorted(used)),
                      *((n, _resource_rules(n)) for n in controllers)]:
        rules += own
        subjects.append({"id": name, "usernames": [name]})
        policies.append({"rules": [rule["id"] for rule in own], "subjects": [name]})
    if zids:
        rules += _router_rules()
        subjects.append({"id": "mesh:routers", "zids": list[JsonValue](zids)})
        policies.append({"rules": ["routers:forward"], "subjects": ["mesh:routers"]})
    return {"enabled": True, "default_permission": "deny", "rules": rules,
            "subjects": subjects, "policies": policies}
