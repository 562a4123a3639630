"""The reasoner in the place of RobEthiChor-ROS's Ethical Context Manager and Ethics Manager.

A pure state machine: JSON texts in (what the ROS robot publishes on
``ethic_profile``, ``user_status`` and ``monitored_properties``), JSON texts
out (what its Negotiation Manager reads on ``current_context`` and
``active_profile``, and the answer of ``user_status_service``). No I/O, no
clock (the time of an observation is passed in), no threads; the bridge
(``_bridge``) only moves bytes.

What the ROS nodes do, and what this does instead:

* ``ethic_profile``: the Ethics Manager merges the uploaded contexts into the
  profile (a context named again is replaced, the others stay). Same here,
  but the merged profile is loaded through the project's legacy JSON path and
  validated with SHACL before it replaces the previous one.
* ``user_status``: the Context Manager keeps the last status and answers
  ``user_status_service`` with it, in its key order, which the Negotiation
  Manager reads as the disclosure order. Same here, after validation, and the
  answer also carries every condition the rules infer (a boarding emergency
  from a flight monitor's properties) after the user's own, as true, unless
  the user said otherwise: the user's own "no" wins over an inference.
* ``monitored_properties``: the Context Manager merges the properties into
  its context model and publishes it on ``current_context`` when it changed;
  the Ethics Manager then publishes ``profile[context["location"]]`` on
  ``active_profile`` when the location changed. Here the merged context is
  validated and reasoned on (rules, then the SPARQL selection of the active
  context profile, which walks up the context class hierarchy), and
  ``active_profile`` carries the grades of the selected context profile as
  ``{disposition: grade}`` in the key order of the uploaded profile, which is
  exactly the text the ROS Ethics Manager publishes when the location names a
  context of the profile. ``observed_at`` (the time the rules compare with) is
  the message's own when it has one (then it is part of the context, and
  validated with it), else the time the bridge received it, handed to the
  rules as an observation of the bridge's own clock (so it never makes a
  context "changed", and a context seen before is not validated again).

An upload that cannot be read, does not conform, or leaves no active profile
changes nothing: it is answered with a ``Report`` and the previous profile,
status and context stay in force (the ROS nodes would raise on it and stop).
A profile that arrives after the context is applied at once (the ROS Ethics
Manager waits for the next location change).
"""

from __future__ import annotations

import json
from collections import OrderedDict
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Any

from rdflib import XSD, Graph, Literal, URIRef

from robethichor._errors import InputError, InvalidInputError, RobEthiChorError
from robethichor._model import local_name
from robethichor._resources import data_dir
from robethichor.ontology import (
    RE,
    Context,
    Document,
    Domain,
    Observations,
    Profile,
    RuleOptions,
    Situation,
    Status,
    legacy_active_profile,
    load_context,
    load_domain,
    load_profile,
    load_status,
    read_json,
)

__all__ = [
    "ACTIVE_PROFILE",
    "CURRENT_CONTEXT",
    "ETHIC_PROFILE",
    "MONITORED_PROPERTIES",
    "OBSERVED_AT",
    "USER_STATUS",
    "Outcome",
    "Report",
    "ROS_NAMES",
    "RosReasoner",
    "load_bridge_domain",
]

ETHIC_PROFILE = "ethic_profile"
USER_STATUS = "user_status"
MONITORED_PROPERTIES = "monitored_properties"
CURRENT_CONTEXT = "current_context"
ACTIVE_PROFILE = "active_profile"
#: The monitored property that carries the time of the observation.
OBSERVED_AT = "observed_at"
#: Most contexts a merged profile and most properties a merged context may hold:
#: merging never lets a stream of uploads grow the state (and its validation) without end.
MAX_MERGED = 256

#: The RobEthiChor-ROS names of context attributes (``re:legacyName`` annotations).
ROS_NAMES = Path(__file__).resolve().parent / "ros-names.ttl"

_KEPT = {
    ETHIC_PROFILE: "the previous ethic profile stays in force",
    USER_STATUS: "the previous user status stays in force",
    MONITORED_PROPERTIES: "the previous context and active profile stay in force",
}


@dataclass(frozen=True, slots=True)
class Report:
    """Why an upload was refused (``error``: ``unreadable``, ``invalid``, ``internal``), or
    the warnings of one that was accepted (``error`` ``warning``, ``accepted`` true: e.g.
    a condition the ontologies do not know, which weighs 0 as in RobEthiChor-ROS).

    ``message`` is the loader's or validator's, which names the term at fault
    (a disposition, a context, a grade's scale); it goes on the robot's own
    ``robethichor/report`` topic for whoever uploaded, never into the log.
    """

    topic: str
    error: str
    message: str
    accepted: bool = False

    def to_json(self, *, limit: int | None = None) -> str:
        """The report as JSON (ASCII), its message cut so the whole is at most ``limit`` bytes.

        Warnings for thousands of unknown conditions can run to megabytes,
        more than the bridge's readers accept; the cut is marked at its end.
        """
        body: dict[str, Any] = {"topic": self.topic, "accepted": self.accepted,
                                "error": self.error, "message": self.message}
        if not self.accepted:
            body["kept"] = _KEPT.get(self.topic, "the previous state stays in force")
        text = json.dumps(body)
        if limit is None or len(text) <= limit:
            return text
        note = f" ... [cut: the report is capped at {limit} bytes]"
        budget = limit - len(json.dumps({**body, "message": note}))
        message = self.message[:max(budget, 0)]
        while message and (size := len(json.dumps(message)) - 2) > budget:
            # Escapes (\u00e9, \") take more than a byte: shrink in proportion, and by one
            # character at least, so this ends.
            message = message[:min(len(message) - 1, len(message) * budget // size)]
        body["message"] = message + note
        return json.dumps(body)


def _warned(topic: str, outcome: Outcome, document: Profile | Status | Context) -> Outcome:
    """``outcome`` with a ``warning`` report when ``document`` loaded with warnings."""
    warnings = document.warnings
    if not warnings or outcome.report is not None:
        return outcome
    text = "; ".join(sorted({w.message for w in warnings}))
    return Outcome(published=outcome.published,
                   report=Report(topic, "warning", text, accepted=True))


@dataclass(frozen=True, slots=True)
class Outcome:
    """What one input caused: messages to publish, in order, or a report."""

    published: tuple[tuple[str, str], ...] = ()
    report: Report | None = None

    def text(self, topic: str) -> str | None:
        """The last text published on ``topic``, if any."""
        found = [text for name, text in self.published if name == topic]
        return found[-1] if found else None


@dataclass(frozen=True, slots=True)
class _State:
    profile_raw: Mapping[str, Any] | None = None
    profile: Profile | None = None
    status_raw: Mapping[str, Any] | None = None
    status: Status | None = None
    context_raw: Mapping[str, Any] | None = None
    context: Context | None = None
    situation: Situation | None = None
    active: str | None = None  # the active_profile text in force


class RosReasoner:
    """One robot's profile, status and context, reasoned on as the ROS topics deliver them.

    ``name`` (the robot's, e.g. its namespace) only names the nodes minted for
    its documents, so two bridges never share one.
    """

    def __init__(self, domain: Domain, *, name: str = "robot",
                 rule_options: RuleOptions | None = None) -> None:
        self._domain = domain
        self._base = f"urn:robethichor:ros:{name.strip('/').replace('/', '.') or 'robot'}"
        self._options = rule_options
        self._state = _State()
        # Validated contexts by their JSON text (the same text is the same graph and
        # the same report), and the active_profile text per context profile of the
        # profile in force (grades change only with the profile).
        self._contexts: OrderedDict[str, Context] = OrderedDict()
        self._texts: dict[str, str] = {}
        self._texts_of: Profile | None = None
        self._now: datetime | None = None

    # -- views --------------------------------------------------------------------

    @property
    def active_profile(self) -> str | None:
        """The text last published on ``active_profile`` (None before the first)."""
        return self._state.active

    @property
    def current_context(self) -> str | None:
        raw = self._state.context_raw
        return None if raw is None or self._state.context is None else _dumps(raw)

    @property
    def situation(self) -> Situation | None:
        return self._state.situation

    def user_status_reply(self) -> str:
        """The ``data`` of the ``user_status_service`` response: the status plus inferences."""
        state = self._state
        reply: dict[str, Any] = dict(state.status_raw or {})
        if state.situation is not None:
            for condition in state.situation.conditions:
                if condition.inferred_by is None:
                    continue
                name = self._domain.legacy_name(condition.term) or local_name(condition.term)
                reply.setdefault(name, True)
        return _dumps(reply)

    # -- inputs -------------------------------------------------------------------

    def on_ethic_profile(self, text: str) -> Outcome:
        return self._guard(ETHIC_PROFILE, lambda: self._profile(text))

    def on_user_status(self, text: str) -> Outcome:
        return self._guard(USER_STATUS, lambda: self._status(text))

    def on_monitored_properties(self, text: str, *, now: datetime) -> Outcome:
        """Merge a monitor's properties; ``now`` is when they were received (timezone-aware)."""
        return self._guard(MONITORED_PROPERTIES, lambda: self._monitored(text, now))

    def _guard(self, topic: str, step: Callable[[], Outcome]) -> Outcome:
        try:
            return step()
        except InputError as error:
            return Outcome(report=Report(topic, "unreadable", error.message))
        except InvalidInputError as error:
            return Outcome(report=Report(topic, "invalid", error.message))
        except RobEthiChorError as error:
            return Outcome(report=Report(topic, "invalid", error.message))

    def _object(self, topic: str, text: str) -> dict[str, Any]:
        data = read_json(f"{topic} message", text=text)
        if not isinstance(data, dict):
            raise InputError("expected a JSON object", source=f"{topic} message")
        return data

    def _profile(self, text: str) -> Outcome:
        data = self._object(ETHIC_PROFILE, text)
        merged = _bounded(ETHIC_PROFILE, "contexts", {**(self._state.profile_raw or {}), **data})
        profile = load_profile(
            Document(_dumps(merged), format="json", source=f"{ETHIC_PROFILE} message"),
            domain=self._domain, base=f"{self._base}:profile",
        )
        old = self._state
        new = _State(merged, profile, old.status_raw, old.status, old.context_raw, old.context)
        return _warned(ETHIC_PROFILE, self._commit(new, refresh=True), profile)

    def _status(self, text: str) -> Outcome:
        data = self._object(USER_STATUS, text)
        status = load_status(
            Document(_dumps(data), format="json", source=f"{USER_STATUS} message"),
            domain=self._domain, base=f"{self._base}:status",
        )
        old = self._state
        new = _State(old.profile_raw, old.profile, data, status, old.context_raw, old.context)
        return _warned(USER_STATUS, self._commit(new, refresh=False), status)

    def _monitored(self, text: str, now: datetime) -> Outcome:
        data = self._object(MONITORED_PROPERTIES, text)
        old = self._state
        merged = _bounded(MONITORED_PROPERTIES, "properties", {**(old.context_raw or {}), **data})
        if OBSERVED_AT not in data:
            merged.pop(OBSERVED_AT, None)  # an earlier message's time is not this one's
        changed = merged != (old.context_raw or {})
        clock = None if OBSERVED_AT in merged else now
        if "location" not in merged:
            # Nothing to reason on yet (the ROS Ethics Manager would fail on it):
            # keep the properties until a location arrives.
            self._state = _State(old.profile_raw, old.profile, old.status_raw, old.status,
                                 merged, None)
            return Outcome()
        context = self._context(_dumps(merged))
        new = _State(old.profile_raw, old.profile, old.status_raw, old.status, merged, context)
        outcome = self._commit(new, refresh=False,
                               context_changed=changed or old.context is None, now=clock)
        return _warned(MONITORED_PROPERTIES, outcome, context)

    def _context(self, text: str) -> Context:
        found = self._contexts.get(text)
        if found is None:
            found = load_context(
                Document(text, format="json", source=f"{MONITORED_PROPERTIES} message"),
                domain=self._domain, base=f"{self._base}:context",
            )
            self._contexts[text] = found
            if len(self._contexts) > 64:
                self._contexts.popitem(last=False)
        else:
            self._contexts.move_to_end(text)
        return found

    # -- plan and commit ------------------------------------------------------------

    def _commit(self, new: _State, *, refresh: bool, context_changed: bool = False,
                now: datetime | None = None) -> Outcome:
        """Reason on ``new``; make it the state only if that succeeds (else raise).

        ``now`` is the bridge's clock for a context without ``observed_at``
        (None: keep the time of the last such message).
        """
        clock = now if now is not None or context_changed else self._now
        situation, active = self._plan(new, clock)
        self._now = clock
        old = self._state
        self._state = _State(
            new.profile_raw, new.profile, new.status_raw, new.status, new.context_raw,
            new.context, situation, active if active is not None else old.active,
        )
        published: list[tuple[str, str]] = []
        if context_changed:
            published.append((CURRENT_CONTEXT, _dumps(new.context_raw or {})))
        if active is not None and (refresh or active != old.active):
            published.append((ACTIVE_PROFILE, active))
        return Outcome(published=tuple(published))

    def _plan(self, state: _State, now: datetime | None) -> tuple[Situation | None, str | None]:
        if state.context is None:
            return None, None
        profile = state.profile if state.profile is not None else _no_profile()
        situation = Situation(
            self._domain, profile=profile, status=state.status, context=state.context,
            observations=None if now is None else self._clock_observation(now),
            rule_options=self._options,
        )
        if state.profile is None:
            return situation, None
        if situation.active_profile is None:
            raise InvalidInputError(
                f"no active profile for this context: {situation.active_profile_reason}"
            )
        return situation, self._active_text(situation, state.profile_raw or {})

    def _clock_observation(self, now: datetime) -> Observations:
        """The bridge's clock as an observation about the context: ``re:observedAt now``."""
        graph = Graph()
        graph.add((URIRef(f"{self._base}:clock"), RE.observedAt,
                   Literal(now.isoformat(), datatype=XSD.dateTime)))
        return Observations(graph=graph, source="<the bridge's clock>")

    def _active_text(self, situation: Situation, raw: Mapping[str, Any]) -> str:
        """``{disposition: grade}`` of the active context profile, in the upload's key order."""
        active = situation.active_profile
        assert active is not None
        if self._texts_of is not situation.profile:  # a new profile: the old texts are stale
            self._texts, self._texts_of = {}, situation.profile
        key = str(active.context_profile)
        found = self._texts.get(key)
        if found is None:
            found = self._texts[key] = self._grades_text(situation, raw)
        return found

    def _grades_text(self, situation: Situation, raw: Mapping[str, Any]) -> str:
        grades = legacy_active_profile(situation)
        active = situation.active_profile
        assert active is not None
        cls = active.context_class
        label = self._domain.legacy_name(cls) or local_name(cls)
        order = raw.get(label)
        if isinstance(order, Mapping) and set(order) == set(grades):
            return _dumps({key: grades[key] for key in order})
        return _dumps(grades)


def _bounded(topic: str, what: str, merged: dict[str, Any]) -> dict[str, Any]:
    if len(merged) > MAX_MERGED:
        raise InputError(f"merged, this would hold {len(merged)} {what}; at most {MAX_MERGED}",
                         source=f"{topic} message")
    return merged


def _dumps(data: Mapping[str, Any]) -> str:
    """JSON as the ROS nodes write it (Python's ``json.dumps`` defaults)."""
    return json.dumps(data)


def _no_profile() -> Profile:
    """A profile with no context profiles: what the context is does not depend on grades."""
    return Profile(graph=Graph(), iri="urn:robethichor:ros:no-profile", user=None,
                   source="<no profile>")


def load_bridge_domain(paths: Iterable[str | Path] = (), *,
                       free_context_names: bool | None = None) -> Domain:
    """The domain the bridge reasons with: ``paths`` (default: the bundled ontologies) + names.

    ``ros-names.ttl`` gives the context attributes the names ROS monitors use
    (``flight_time``, ``gate_changed``, ...), so their properties convert to
    the typed attributes the rules read. ``free_context_names`` as for
    ``load_domain``; by default a context name the domain does not know is an
    error, except with a domain made only of the paper's JSON files, which
    cannot declare contexts.
    """
    chosen = [Path(p) for p in paths]
    if free_context_names is None:
        free_context_names = bool(chosen) and all(p.suffix == ".json" for p in chosen)
    if not chosen:
        chosen = sorted(p for p in data_dir("ontologies").glob("*.ttl") if p.name != "core.ttl")
    return load_domain([*chosen, ROS_NAMES], free_context_names=free_context_names)
