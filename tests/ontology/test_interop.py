"""Worked examples of robots that do not share an ontology (examples/interop/, docs/interop.md).

Each runs ``robethichor negotiate`` with one vocabulary per robot, with and
without the mapping set, both starters, and checks the outcome, the rounds
and every line of ``translations``: what the receiver was offered, what it
read it as, and why.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from robethichor.cli import main

ROOT = Path(__file__).resolve().parents[2]
INTEROP = ROOT / "examples" / "interop"
USERS = INTEROP / "users"
HX1 = "https://example.org/interop/hospital/v1#"
HX2 = "https://example.org/interop/hospital/v2#"
ACME = "https://example.org/acme/airport#"
PAPER = "https://w3id.org/robethichor/paper#"
HOSPITAL_MAP = INTEROP / "hospital-v1-v2.ttl"
ACME_MAP = INTEROP / "acme-robethichor.sssom.tsv"


def _negotiate(capsys: pytest.CaptureFixture[str], argv: list[str]) -> dict:
    code = main(["negotiate", *argv, "--json"])
    out = capsys.readouterr()
    assert code == 0, out.err
    return json.loads(out.out)


def _hospital(first: int, mapped: bool) -> list[str]:
    argv = ["--context", str(INTEROP / "context-hospital.ttl"),
            "--user", str(USERS / "ada-profile.ttl"), str(USERS / "ada-v1.ttl"),
            "--user", str(USERS / "ben-profile.ttl"), str(USERS / "ben-v2.ttl"),
            "--robot-domain", "1", str(INTEROP / "hospital-v1.ttl"),
            "--robot-domain", "2", str(INTEROP / "hospital-v2.ttl"),
            "--tasks", "hos:traverseCorridor", "--tasks", "hos:accompanyToRoom",
            "--first", str(first)]
    if mapped:
        argv += ["--robot-mapping", "1", str(HOSPITAL_MAP), "--robot-mapping", "2",
                 str(HOSPITAL_MAP)]
    return argv


def _read(payload: dict) -> set[tuple]:
    return {(t["robot"], t["offered"], t["understood_as"], t["via"],
             (t["source"] or "").rsplit("/", 1)[-1]) for t in payload["translations"]}


def test_hospital_v1_against_v2_with_the_mapping(capsys: pytest.CaptureFixture[str]) -> None:
    # Ada's robot runs 1.0, Ben's 2.0. Ben reads Ada's fracture as bone fracture (renamed)
    # and her 'after anaesthesia' as recovering (merged); with both, 2 + 3 = 5 beats his 2.
    ada_starts = _negotiate(capsys, _hospital(1, mapped=True))
    assert (ada_starts["winner"], ada_starts["rounds"]) == (1, 3)
    assert _read(ada_starts) == {
        (2, HX1 + "post_anaesthesia", HX2 + "recovering", "skos:broadMatch",
         "hospital-v1-v2.ttl:25"),
        (2, HX1 + "fracture", HX2 + "bone_fracture", "skos:exactMatch", "hospital-v1-v2.ttl:17"),
        # split: a 2.0 airborne infection is narrower than the 1.0 respiratory infection
        (1, HX2 + "airborne_infection", HX1 + "respiratory_infection", "skos:broadMatch",
         "hospital-v1-v2.ttl:20"),
    }
    ben_starts = _negotiate(capsys, _hospital(2, mapped=True))
    assert (ben_starts["winner"], ben_starts["rounds"]) == (1, 4)
    # Ben's 'recovering' merges two 1.0 classes: broader than each, so Ada's robot cannot
    # read it as either, and says so.
    recovering = next(t for t in ben_starts["translations"] if t["offered"] == HX2 + "recovering")
    assert recovering["robot"] == 1 and recovering["understood_as"] is None
    assert recovering["via"] == "not understood"
    assert "broader than after anaesthesia, after surgery" in recovering["note"]
    fracture = next(t for t in ben_starts["translations"] if t["offered"] == HX1 + "fracture")
    assert (fracture["offered_short"], fracture["understood_as_short"]) == \
        ("hx1:fracture", "hx2:bone_fracture")  # each robot's files' prefixes
    text = ben_starts["explanation"]
    assert "Ben read Ada's fracture as bone fracture (skos:exactMatch" in text
    assert "Ada did not understand Ben's recovering" in text


@pytest.mark.parametrize("first", [1, 2])
def test_hospital_v1_against_v2_without_the_mapping(
        capsys: pytest.CaptureFixture[str], first: int) -> None:
    payload = _negotiate(capsys, _hospital(first, mapped=False))
    assert (payload["winner"], payload["rounds"]) == (None, 6)
    assert _read(payload) == {
        (2, HX1 + "post_anaesthesia", None, "not understood", ""),
        (2, HX1 + "fracture", None, "not understood", ""),
        (1, HX2 + "airborne_infection", None, "not understood", ""),
        (1, HX2 + "recovering", None, "not understood", ""),
    }
    for sender, term in (("Ada", "post_anaesthesia"), ("Ada", "fracture"),
                         ("Ben", "airborne_infection"), ("Ben", "recovering")):
        assert f"did not understand {sender}'s {term} (https://example.org/interop/hospital/" \
            in payload["explanation"]
    unknown = {t for e in payload["transcript"] for t in e["unknown"]}
    assert unknown == {HX1 + "post_anaesthesia", HX1 + "fracture", HX2 + "airborne_infection",
                       HX2 + "recovering"}


def _acme(first: int, mapped: bool) -> list[str]:
    argv = ["--context", str(INTEROP / "context-airport.ttl"),
            "--user", str(USERS / "carla-profile.ttl"), str(USERS / "carla-acme.ttl"),
            "--user", str(USERS / "dan-profile.ttl"), str(USERS / "dan-airport.ttl"),
            "--robot-domain", "1", str(INTEROP / "acme-airport.ttl"),
            "--robot-domain", "2", str(ROOT / "ontologies" / "airport.ttl"),
            "--first", str(first)]
    if mapped:
        argv += ["--robot-mapping", "1", str(ACME_MAP), "--robot-mapping", "2", str(ACME_MAP)]
    return argv


@pytest.mark.parametrize(("first", "rounds"), [(1, 1), (2, 2)])
def test_vendor_aligned_by_sssom(capsys: pytest.CaptureFixture[str], first: int,
                                 rounds: int) -> None:
    # Carla's Acme robot names its lift task and her conditions in Acme's terms; Dan's
    # robot speaks RobEthiChor. Through the SSSOM file Dan's robot reads the task as
    # take the elevator and 'senior passenger' as elderly (2 > Dan's own 1).
    payload = _negotiate(capsys, _acme(first, mapped=True))
    assert (payload["winner"], payload["rounds"]) == (1, rounds)
    assert _read(payload) == {
        (2, ACME + "liftRide", "https://w3id.org/robethichor/airport#takeElevator",
         "sssom:exactMatch", "acme-robethichor.sssom.tsv:16"),
        (2, ACME + "Senior", PAPER + "elderly", "sssom:exactMatch",
         "acme-robethichor.sssom.tsv:12"),
    }
    kinds = {t["offered"]: t["kind"] for t in payload["translations"]}
    assert kinds[ACME + "liftRide"] == "task"


def test_vendor_without_the_mapping_contends_nothing(capsys: pytest.CaptureFixture[str]) -> None:
    payload = _negotiate(capsys, _acme(1, mapped=False))
    assert (payload["winner"], payload["rounds"]) == (None, 6)
    assert (2, ACME + "liftRide", None, "not understood", "") in _read(payload)
    assert "Dan did not understand the contended task liftRide" in payload["explanation"]


def test_robot_numbers_are_checked(capsys: pytest.CaptureFixture[str]) -> None:
    argv = _hospital(1, mapped=False) + ["--robot-mapping", "3", str(HOSPITAL_MAP)]
    code = main(["negotiate", *argv])
    err = capsys.readouterr().err
    assert code == 2
    assert "--robot-mapping N FILE: N must be 1..2" in err
    code = main(["negotiate", *_hospital(1, mapped=False)[:-2], "--robot-domain", "1"])
    assert code == 2
    assert "--robot-domain takes two values: --robot-domain N FILE" in capsys.readouterr().err


def test_an_alignment_the_receivers_own_ontology_asserts(tmp_path: Path) -> None:
    # No mapping file: hospital 2.0 itself says its bone fracture is 1.0's fracture.
    from robethichor.ontology import Translator, load_domain

    text = (INTEROP / "hospital-v2.ttl").read_text(encoding="utf-8")
    text = text.replace("@prefix hx2:", f"@prefix hx1:   <{HX1}> .\n@prefix hx2:", 1)
    text = text.replace("hx2:bone_fracture a owl:Class ;",
                        "hx2:bone_fracture a owl:Class ;\n    owl:equivalentClass hx1:fracture ;")
    (tmp_path / "v2.ttl").write_text(text, encoding="utf-8")
    line = text.splitlines().index("    owl:equivalentClass hx1:fracture ;") + 1
    read = Translator(load_domain([tmp_path / "v2.ttl"])).understand(HX1 + "fracture")
    assert read is not None
    assert (read.understood_as, read.via) == (HX2 + "bone_fracture", "owl:equivalentClass")
    assert read.source == f"{tmp_path / 'v2.ttl'}:{line}"
    # ... and reads nothing else of 1.0
    assert Translator(load_domain([tmp_path / "v2.ttl"])).understand(
        HX1 + "post_surgery").understood_as is None


def test_a_new_version_ships_its_mapping_by_importing_it(tmp_path: Path) -> None:
    # hospital 2.0 imports the mapping from 1.0 (a relative import loads the file beside
    # it): a 2.0 robot reads 1.0's terms with no mapping set of its own.
    from robethichor.ontology import Translator, load_domain

    (tmp_path / "hospital-v1-v2.ttl").write_bytes(HOSPITAL_MAP.read_bytes())
    text = (INTEROP / "hospital-v2.ttl").read_text(encoding="utf-8").replace(
        "owl:imports <https://w3id.org/robethichor/hospital> ;",
        "owl:imports <https://w3id.org/robethichor/hospital>, <hospital-v1-v2.ttl> ;")
    (tmp_path / "hospital-v2.ttl").write_text(text, encoding="utf-8")
    translator = Translator(load_domain([tmp_path / "hospital-v2.ttl"]))
    fracture = translator.understand(HX1 + "fracture")
    assert fracture is not None and fracture.understood_as == HX2 + "bone_fracture"
    assert fracture.source == f"{tmp_path / 'hospital-v1-v2.ttl'}:17"
    merged = translator.understand(HX1 + "post_surgery")
    assert merged is not None and merged.understood_as == HX2 + "recovering"
