"""The routers' access-control block for a fleet: each robot may use only its own keys.

Zenoh routers enforce ACLs per authenticated subject (here: the robot's
user name under Zenoh's user/password authentication; a TLS certificate's
common name works the same way with ``cert_common_names``). For robot N at
resources R, everything not allowed is denied:

* ingress from N: ``put`` on ``robethichor/fleet/<R>/to/*`` and ``.../all``;
  ``declare_subscriber`` only on ``.../to/N`` and ``.../all``; a liveliness
  token only on ``.../alive/<round>/<digest>/N`` (and its ``/yield`` and
  ``/open`` markers); liveliness subscribers and queries on
  ``.../alive/**``;
* egress to N: ``put`` on ``.../to/N`` and ``.../all``; liveliness on
  ``.../alive/**`` (and the replies to its liveliness queries).

So a robot can neither listen to another's messages nor hold another's
liveliness token, and an authenticated client that is no fleet robot reaches
nothing. Speaking *as* another robot in a message is stopped by the frame
signatures, not by the ACL.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

__all__ = ["fleet_acl"]

_P = "robethichor/fleet"


def fleet_acl(robots: Mapping[str, Iterable[str]]) -> dict[str, Any]:
    """The ``access_control`` configuration for ``robots`` (name -> its resources)."""
    rules: list[dict[str, Any]] = []
    subjects: list[dict[str, Any]] = []
    policies: list[dict[str, Any]] = []
    for name in sorted(robots):
        resources = sorted(set(robots[name]))
        if not resources:
            continue
        def keys(*tails: str, resources: list[str] = resources) -> list[str]:
            return [f"{_P}/{r}/{t}" for r in resources for t in tails]

        own = [
            {"id": f"{name}:put", "permission": "allow", "flows": ["ingress"],
             "messages": ["put"], "key_exprs": keys("to/*", "all")},
            {"id": f"{name}:subscribe", "permission": "allow", "flows": ["ingress"],
             "messages": ["declare_subscriber"], "key_exprs": keys(f"to/{name}", "all")},
            {"id": f"{name}:token", "permission": "allow", "flows": ["ingress"],
             "messages": ["liveliness_token"],
             "key_exprs": keys(f"alive/*/*/{name}", f"alive/*/*/{name}/*")},
            {"id": f"{name}:watch", "permission": "allow", "flows": ["ingress", "egress"],
             "messages": ["declare_liveliness_subscriber", "liveliness_query",
                          "liveliness_token", "reply"],
             "key_exprs": keys("alive/**")},
            {"id": f"{name}:deliver", "permission": "allow", "flows": ["egress"],
             "messages": ["put"], "key_exprs": keys(f"to/{name}", "all")},
        ]
        rules += own
        subjects.append({"id": name, "usernames": [name]})
        policies.append({"rules": [rule["id"] for rule in own], "subjects": [name]})
    return {"enabled": True, "default_permission": "deny", "rules": rules,
            "subjects": subjects, "policies": policies}
