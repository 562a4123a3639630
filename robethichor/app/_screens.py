"""What each screen shows, computed from the agent's current state (no state of its own).

The robot's knowledge comes from the same objects the negotiation uses: the
Ethics Manager's executed ``ActiveState`` (its ``Situation``, active profile
and graded set) when there is one, else a ``Situation`` built from the
Ethical Context Manager's documents exactly as the Ethics Manager builds it,
so the screens can show what the rules infer before a profile exists.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from rdflib import RDF, Graph

from robethichor._model import GradedSet
from robethichor.agent import Agent
from robethichor.ontology import ActiveProfile, Context, Profile, Situation

from ._documents import profile_grades
from ._interop import interop_view
from ._terms import DomainTerms

__all__ = ["Knowledge", "knowledge", "negotiation_view", "rule_label"]


@dataclass
class Knowledge:
    """The robot's view of its user now."""

    situation: Situation | None
    active: ActiveProfile | None
    graded: GradedSet | None
    reason: str | None


def _situation(agent: Agent) -> Situation | None:
    state = agent.ethics_manager.active
    if state is not None:
        return state.situation
    cm = agent.context_manager
    if cm.context is None and cm.observations is None:
        return None
    profile = agent.ethics_manager.profile or Profile(
        graph=Graph(), iri="urn:robethichor:no-profile", user=None, source="<no profile>")
    context = cm.context or Context(
        graph=Graph(), iri=f"urn:robethichor:agent:{agent.name}:context", source="<observations>")
    return Situation(agent.domain, profile=profile, status=cm.status, context=context,
                     observations=cm.observations)


def knowledge(agent: Agent) -> Knowledge:
    """What the robot knows: the situation, the active profile and the graded set, if any."""
    state = agent.ethics_manager.active
    if state is not None:
        return Knowledge(state.situation, state.active, state.graded,
                         state.situation.active_profile_reason)
    situation = _situation(agent)
    return Knowledge(situation, None, None, None)


def rule_label(terms: DomainTerms, rule: str | None, t: Callable[..., str]) -> str:
    """A rule's name for people: the catalogue's, else its file name made readable."""
    if not rule:
        return ""
    name = rule.rsplit(":", 1)[-1].rsplit("/", 1)[-1].rsplit("#", 1)[-1]
    try:
        return t(f"rule.{name}")
    except KeyError:
        return name.replace("_", " ")


def context_view(agent: Agent, terms: DomainTerms, lang: str,
                 t: Callable[..., str]) -> dict[str, Any]:
    """The "what the robot knows" screen."""
    known = knowledge(agent)
    situation = known.situation
    out: dict[str, Any] = {"classes": [], "active": None, "chain": [], "weights": [],
                           "reason": known.reason}
    if situation is None:
        return out
    inferred_by = {i.object: i.rule for i in situation.inferences if i.predicate == str(RDF.type)}
    asserted = set(situation.asserted_context_classes)
    direct = _most_specific(terms, situation.context_classes)
    for cls in situation.context_classes:
        label = terms.label(cls, lang)
        if cls in inferred_by:
            text = t("knows.class.inferred", label=label,
                     rule=rule_label(terms, inferred_by[cls], t))
        elif cls in asserted and cls in direct:
            text = t("knows.class.asserted", label=label)
        else:
            text = t("knows.class.broader", label=label)
        out["classes"].append({"iri": cls, "text": text, "specific": cls in direct})
    if known.active is not None:
        chosen = known.active.context_class
        graded = {cls for cls, _ in profile_grades(agent.ethics_manager.profile)}
        chain = _chain_up(terms, direct, chosen)
        out["chain"] = [{"iri": c, "text": t("knows.chain.has" if c in graded else
                                             "knows.chain.none", label=terms.label(c, lang))}
                        for c in chain]
        if chosen in direct:
            out["active"] = t("knows.profile.own", label=terms.label(chosen, lang))
        else:
            here = ", ".join(terms.label(c, lang) for c in sorted(direct))
            out["active"] = t("knows.profile.fallback", here=here,
                              label=terms.label(chosen, lang))
    out["weights"] = _weights(situation, known.graded, terms, lang, t)
    return out


def _most_specific(terms: DomainTerms, classes: tuple[str, ...]) -> set[str]:
    """The classes of the context none of whose subclasses is also a class of it."""
    present = set(classes)
    broader_of = {c: set(terms.context_parents(c)) for c in present}
    covered = {p for c in present for p in _ancestors(terms, c)}
    return {c for c in present if c not in covered} or present or set(broader_of)


def _ancestors(terms: DomainTerms, cls: str) -> set[str]:
    seen: set[str] = set()
    todo = terms.context_parents(cls)
    while todo:
        parent = todo.pop()
        if parent not in seen:
            seen.add(parent)
            todo.extend(terms.context_parents(parent))
    return seen


def _chain_up(terms: DomainTerms, start: set[str], chosen: str) -> list[str]:
    """The classes walked from the most specific ones up to the chosen one, breadth first."""
    chain: list[str] = []
    level = sorted(start)
    while level:
        nxt: list[str] = []
        for cls in level:
            if cls in chain:
                continue
            chain.append(cls)
            if cls == chosen:
                return chain
            nxt.extend(terms.context_parents(cls))
        level = sorted(set(nxt))
    return chain


def _weights(situation: Situation, graded: GradedSet | None, terms: DomainTerms, lang: str,
             t: Callable[..., str]) -> list[dict[str, Any]]:  # Any: template values
    """One entry per true condition: weight, contributions and bar geometry for the chart."""
    if graded is None:
        return []
    rows: list[dict[str, Any]] = []
    for condition in situation.conditions:
        contributions: list[dict[str, Any]] = []
        for c in graded.contributions.get(condition.term, ()):
            name = terms.label(c.disposition, lang)
            text = (t("knows.contribution.na", disposition=name) if c.grade is None
                    else t("knows.contribution", disposition=name, value=c.value))
            contributions.append({"label": name, "value": c.value, "text": text,
                                  "task": terms.label(c.task, lang)})
        rows.append({
            "iri": condition.term,
            "label": terms.label(condition.term, lang),
            "weight": graded.weight(condition.term),
            "disclosable": condition.disclosable,
            "rule": rule_label(terms, condition.inferred_by, t) if condition.inferred_by else "",
            "contributions": contributions,
        })
    scale = max([abs(c["value"]) for r in rows for c in r["contributions"]] + [1])
    for row in rows:
        for c in row["contributions"]:
            c["width"] = round(100 * abs(c["value"]) / scale)
            c["negative"] = c["value"] < 0
    return rows


def negotiation_view(record: dict[str, Any], terms: DomainTerms, lang: str,
                     t: Callable[..., str]
                     ) -> dict[str, Any]:
    """One negotiation as the user sees it: only what our robot disclosed, never the peer's."""
    disclosed: list[str] = []
    for entry in record.get("transcript", ()):
        if entry.get("from") == "me" and entry.get("kind") == "offer":
            disclosed.extend(terms.label(term, lang) for term in entry.get("disclosed", ()))
    outcome = record.get("outcome") or "none"
    resource = record.get("resource")
    resource_text = t(f"neg.resource.{resource}") if resource in ("elevator", "corridor") else (
        resource or "-")
    decision = t(f"neg.decision.{record['decision']}") if record.get("decision") in (
        "proceed", "wait") else str(record.get("decision"))
    verb = t(f"neg.verb.{record['decision']}") if record.get("decision") in (
        "proceed", "wait") else str(record.get("decision"))
    summary = t(f"neg.summary.{outcome}", rounds=record.get("rounds"), peer=record["peer"],
                decision=verb) if outcome in ("winner", "loser", "no-agreement", "none") else ""
    return {
        "id": record["id"],
        "summary": summary,
        "peer": record["peer"],
        "resource": resource_text,
        "outcome": t(f"neg.outcome.{outcome}") if outcome in (
            "winner", "loser", "no-agreement", "none") else outcome,
        "outcome_key": outcome,
        "rounds": record.get("rounds"),
        "decision": decision,
        "decision_key": record.get("decision"),
        "fallback": record.get("fallback"),
        "action": t(f"neg.action.{record['action']}") if record.get("action") in (
            "proceed", "wait", "replan") else "",
        "role": t(f"neg.role.{record['role']}") if record.get("role") in (
            "initiator", "responder") else "",
        "explanation": record.get("explanation", ""),
        "disclosed": disclosed,
        "recorded_at": record.get("recorded_at") or 0,
        "interop": interop_view(record, terms, lang, t),
    }
