"""RobEthiApp's parts that need no browser: catalogue, pairing store, forms as RDF, BCBP.

The form documents are loaded with the real loaders and SHACL shapes, so a
form that the app would send is checked exactly as the agent checks it.
"""

from __future__ import annotations

import re
from datetime import date, datetime, timedelta, timezone

import pytest
from agent_support import NoNetwork

from robethichor._errors import InvalidInputError
from robethichor.app import PairingStore, cookie_name
from robethichor.app._bcbp import BoardingPassError, parse_bcbp
from robethichor.app._catalog import LANGUAGES, catalog, choose_language, translate
from robethichor.app._documents import (
    StatusRow,
    control_of,
    observations_document,
    plain,
    profile_document,
    status_document,
)
from robethichor.app._terms import DomainTerms
from robethichor.ontology import Document, load_domain, load_observations, load_profile, load_status

AIR = "https://w3id.org/robethichor/airport#"
PAPER = "https://w3id.org/robethichor/paper#"


@pytest.fixture(scope="module")
def terms() -> DomainTerms:
    return DomainTerms(load_domain())


def test_every_message_is_in_every_language_with_the_same_placeholders():
    fields = re.compile(r"{(\w+)}")
    for key, entry in catalog().items():
        assert set(entry) == set(LANGUAGES), key
        shapes = {lang: sorted(fields.findall(text)) for lang, text in entry.items()}
        assert len({tuple(v) for v in shapes.values()}) == 1, (key, shapes)
        assert all(text.strip() for text in entry.values()), key


def test_language_comes_from_the_session_then_the_browser():
    assert choose_language("it", "en-GB,en;q=0.9") == "it"
    assert choose_language(None, "de-DE,it;q=0.8,en;q=0.5") == "it"
    assert choose_language(None, "fr") == "en"
    assert translate("nav.trip", "it") == "Il mio viaggio"


class _Clock:
    def __init__(self) -> None:
        self.now = 1000.0

    def __call__(self) -> float:
        return self.now


def test_a_pairing_code_works_once_and_only_before_it_expires():
    clock = _Clock()
    store = PairingStore(code_ttl=60, clock=clock)
    code, ttl = store.new_code()
    assert ttl == 60 and len(code) >= 20
    opened = store.redeem(code)
    assert opened is not None
    assert store.redeem(code) is None  # used up
    late, _ = store.new_code()
    clock.now += 61
    assert not store.code_is_valid(late) and store.redeem(late) is None
    assert store.redeem("not-a-code") is None


def test_sessions_check_csrf_and_end_on_unpair():
    store = PairingStore()
    sid, session = store.redeem(store.new_code()[0])
    assert store.session(sid) is session
    assert store.csrf_ok(session, session.csrf)
    assert not store.csrf_ok(session, None) and not store.csrf_ok(session, session.csrf[:-1] + "x")
    store.end(sid)
    assert store.session(sid) is None


def test_an_idle_session_expires():
    clock = _Clock()
    store = PairingStore(session_ttl=10, clock=clock)
    sid, _ = store.redeem(store.new_code()[0])
    clock.now += 11
    assert store.session(sid) is None


def test_cookie_names_differ_per_robot():
    # Browsers send a host's cookies to every port, so two robots on one host need two names.
    assert cookie_name("robot-a") != cookie_name("robot-b")
    assert re.fullmatch(r"[A-Za-z0-9_]+", cookie_name("robot-a"))


def test_a_profile_form_loads_and_an_out_of_scale_grade_names_its_control(terms):
    domain = terms.domain
    airport = next(i for i, n in enumerate(terms.context_classes) if n.iri == AIR + "Airport")
    d3 = terms.dispositions.index(PAPER + "d3")
    body = profile_document("robot", terms, {(airport, d3): "4"})
    profile = load_profile(Document(body, format="turtle", source="form"), domain=domain)
    assert profile.user is not None
    bad = profile_document("robot", terms, {(airport, d3): "9"})
    with pytest.raises(InvalidInputError) as caught:
        load_profile(Document(bad, format="turtle", source="form"), domain=domain)
    messages = [v.message for v in caught.value.report.violations]
    named = {control_of(t, "robot", "profile") for m in messages
             for t in re.findall(r"urn:robethichor:app:\S+?(?=[\s,;)]|$)", m)}
    assert f"g-{airport}-{d3}" in named
    shown = " ".join(plain(m, terms, "robot", "en") for m in messages)
    assert "urn:" not in shown and "https://" not in shown
    assert "Give precedence to the elderly" in shown


def test_a_status_form_keeps_order_privacy_and_an_explicit_no(terms):
    index = {n.iri: i for i, n in enumerate(terms.conditions)}
    rows = [
        StatusRow(index[PAPER + "pregnant"], holds=True, refused=False, disclosable=True, order=2),
        StatusRow(index[PAPER + "elderly"], holds=True, refused=False, disclosable=False, order=1),
        StatusRow(index[AIR + "boarding_emergency"], holds=False, refused=True,
                  disclosable=True, order=None),
    ]
    status = load_status(Document(status_document("robot", terms, rows), format="turtle",
                                  source="form"), domain=terms.domain)
    facts = {(a.condition, a.holds, a.order, a.disclosable) for a in status.assertions}
    assert facts == {(PAPER + "elderly", True, 1, False), (PAPER + "pregnant", True, 2, True),
                     (AIR + "boarding_emergency", False, None, True)}


def test_a_trip_form_is_typed_by_the_ranges(terms):
    attributes = terms.attributes
    by_name = {a.iri.rsplit("#", 1)[1]: i for i, a in enumerate(attributes)}
    assert attributes[by_name["boardingTime"]].input_type == "datetime-local"
    assert attributes[by_name["gateChanged"]].input_type == "checkbox"
    assert attributes[by_name["flightGate"]].input_type == "text"
    now = datetime(2026, 6, 1, 18, 40, tzinfo=timezone(timedelta(hours=2)))
    body, bad = observations_document("robot", attributes, {
        by_name["boardingTime"]: "2026-06-01T18:50", by_name["gateChanged"]: "on",
        by_name["flightGate"]: "42"}, now=now)
    assert bad == {}
    observations = load_observations(Document(body, format="turtle", source="form"),
                                     domain=terms.domain)
    assert len(observations.graph) == 4
    _, bad = observations_document("robot", attributes, {by_name["boardingTime"]: "soon"})
    assert bad == {by_name["boardingTime"]: "soon"}


def test_a_boarding_pass_gives_flight_and_date():
    text = "M1ROSSI/MARIO         EABC123 FCOLHRAZ 0204 152Y012C0042 100"
    boarding = parse_bcbp(text, today=date(2026, 5, 20))
    assert (boarding.origin, boarding.destination, boarding.carrier, boarding.flight) == (
        "FCO", "LHR", "AZ", "204")
    assert boarding.date == date(2026, 6, 1) and boarding.seat == "12C"
    for broken in ("", "X" + text[1:], text[:44] + "999" + text[47:]):
        with pytest.raises(BoardingPassError):
            parse_bcbp(broken)


def test_the_knowledge_screen_spells_out_the_hierarchy_fallback(terms):
    from robethichor.agent import Agent, DocumentKind, MediaType
    from robethichor.app._catalog import translate
    from robethichor.app._screens import context_view

    agent = Agent(name="robot", domain=terms.domain, transport=NoNetwork())
    try:
        hub = next(i for i, n in enumerate(terms.context_classes)
                   if n.iri.endswith("#TransportHub"))
        d3 = terms.dispositions.index(PAPER + "d3")
        agent.upload(DocumentKind.PROFILE, profile_document("robot", terms, {(hub, d3): "4"}),
                     MediaType.TURTLE)
        index = {n.iri: i for i, n in enumerate(terms.conditions)}
        rows = [StatusRow(index[PAPER + "elderly"], holds=True, refused=False,
                          disclosable=True, order=1)]
        agent.upload(DocumentKind.STATUS, status_document("robot", terms, rows),
                     MediaType.TURTLE)
        at_gate = (b"@prefix re: <https://w3id.org/robethichor/core#> .\n"
                   b"@prefix air: <https://w3id.org/robethichor/airport#> .\n"
                   b"<urn:t:here> re:locatedAt <urn:t:gate> . <urn:t:gate> a air:Gate .\n")
        agent.upload(DocumentKind.OBSERVATIONS, at_gate, MediaType.TURTLE)
        view = context_view(agent, terms, "en", lambda k, **f: translate(k, "en", **f))
    finally:
        agent.close()
    texts = [c["text"] for c in view["classes"]]
    assert any(t.startswith("airport: inferred by the rule") for t in texts), texts
    assert view["active"] == ("You have no grades for airport; your grades for transport hub, "
                              "the closest broader kind of place, apply.")
    assert [c["text"] for c in view["chain"]] == ["airport: no grades of yours",
                                                  "transport hub: you have grades for it"]
    (weight,) = view["weights"]
    assert weight["label"] == "elderly" and weight["weight"] == sum(
        c["value"] for c in weight["contributions"])


def test_the_users_an_author_ships_are_found_in_both_layouts(tmp_path):
    from robethichor.app._preview import _pairs

    users = tmp_path / "users"
    (users / "carla").mkdir(parents=True)
    for name in ("ada_profile.ttl", "ada_status.ttl", "bo_profile.ttl",
                 "carla/profile.ttl", "carla/status_lift.ttl"):
        (users / name).write_text("")
    found = [(n, p.relative_to(users).as_posix(), s.relative_to(users).as_posix())
             for n, p, s in _pairs(users)]
    # bo has no status: not an encounter
    assert found == [("ada", "ada_profile.ttl", "ada_status.ttl"),
                     ("carla", "carla/profile.ttl", "carla/status_lift.ttl")]


def test_ontology_words_come_in_the_users_language_else_in_english(terms):
    elderly = "https://w3id.org/robethichor/paper#elderly"
    d3 = "https://w3id.org/robethichor/paper#d3"
    assert terms.label(elderly, "it") == "anziano"
    assert terms.label(elderly, "en") == "elderly"
    assert terms.label(elderly, "fr") == "elderly"  # a language the ontology lacks
    assert terms.description(d3, "it") == "Dare la precedenza agli anziani"
    assert terms.definition(elderly, "it").startswith("L'utente")
