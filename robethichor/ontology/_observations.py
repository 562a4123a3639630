"""What an observations file must contain, and what it may leave to the context.

An observations file describes the situation's context and its user at one
moment: a node for the context (it carries ``re:observedAt``, context
attributes such as a flight's departure time, or ``re:locatedAt``) and a node
for the user (typed ``re:User`` or carrying a user property such as
``re:age``). Both are identified with the situation's own context and user
when a ``Situation`` is built, so their IRIs need not match those of the
context and status files.

The context node need not repeat where the robot is or what kind of place it
is: the context file says so, and the observations only add to it. So a
context node with no type and no location is validated as a plain
``re:Context`` (its class comes from the context it is identified with),
instead of failing with "has no known context class". A node that does say
something -- a type, a location -- is validated as it stands, so a misspelt
class or location is still reported.

It describes one user: two user nodes would both be taken as the situation's
user (``one_user``).
"""

from __future__ import annotations

from rdflib import Graph, URIRef

from robethichor._errors import InvalidInputError

from ._namespaces import RDF, RE
from ._sparql import scratch, select

__all__ = ["as_validated", "one_user"]


def as_validated(graph: Graph, domain_graph: Graph) -> Graph:
    """``graph`` as SHACL must see it: its untyped, unlocated context nodes typed re:Context.

    Returns ``graph`` itself when no node needs it (nothing is copied).
    """
    bare = [
        row.node
        for row in select("observation_nodes", [graph, domain_graph])
        if str(row.role) == "context"
        and (row.node, RDF.type, None) not in graph
        and (row.node, RE.locatedAt, None) not in graph
    ]
    if not bare:
        return graph
    out = scratch()
    out += graph
    for node in bare:
        out.add((node, RDF.type, RE.Context))
    return out


def one_user(graph: Graph, domain_graph: Graph, source: str) -> None:
    """Refuse observations that describe two users or more: each would be taken as the user.

    Every user node of an observations file is identified with the situation's
    user, so ``:dana re:age 30`` and ``:eli re:age 80`` in one file gave Dana both
    ages (and Eli too, when the file was shared).
    """
    users = sorted({row.node for row in select("observation_nodes", [graph, domain_graph])
                    if str(row.role) == "user"}, key=str)
    if len(users) > 1:
        manager = graph.namespace_manager
        names = ", ".join(u.n3(manager) if isinstance(u, URIRef) else "a blank node"
                          for u in users)
        raise InvalidInputError(
            f"{source}: found {len(users)} users ({names}), expected at most one: an "
            "observations file describes one user, the one it is given to (negotiate: "
            "--user-observations N FILE for each user's own)")
