"""IRIs are written with the loaded files' prefixes, the empty prefix ``:`` included.

The museum domain of ``tests/data/authoring`` writes its own terms with
``:`` (as Protégé does) and its users' files bind ``:`` to their own
namespace and ``museum:`` to the domain's: messages, warnings and the
``*_short`` fields of ``--json`` read as those files do.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from robethichor.cli import main
from robethichor.ontology import Names

ROOT = Path(__file__).resolve().parents[2]
AUTHORING = ROOT / "tests" / "data" / "authoring"
MUSEUM = AUTHORING / "museum"
THEO = (MUSEUM / "users" / "theo_profile.ttl", MUSEUM / "users" / "theo_status.ttl")
CARLA = (MUSEUM / "users" / "carla_profile.ttl", MUSEUM / "users" / "carla_status.ttl")


def _run(capsys, *args: object) -> tuple[int, str, str]:
    code = main([str(a) for a in args])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_the_empty_prefix_names_what_no_named_prefix_does_and_never_rebinds_ours():
    names = Names([("", "https://example.org/museum#"), ("re", "https://example.org/not-core#"),
                   ("museum", "https://example.org/museum#")])
    assert names.short("https://example.org/museum#d_quiet") == "museum:d_quiet"
    assert names.short("https://w3id.org/robethichor/core#Grade") == "re:Grade"
    assert names.short("https://example.org/not-core#Grade") == "https://example.org/not-core#Grade"
    only_empty = Names([("", "https://example.org/museum#")])
    assert only_empty.short("https://example.org/museum#d_quiet") == ":d_quiet"
    assert only_empty.expand(":d_quiet") == "https://example.org/museum#d_quiet"
    # A document's own ``:`` wins over the domain's in what is said about it.
    theo = only_empty.extended([("", "https://example.org/museum/users/theo#"),
                                ("museum", "https://example.org/museum#")])
    assert theo.short("https://example.org/museum/users/theo#g-quiet") == ":g-quiet"
    assert theo.short("https://example.org/museum#d_quiet") == "museum:d_quiet"
    # An IRI whose local name would not read back stays whole; a sentence's end is not the IRI's.
    assert only_empty.short("https://example.org/museum#a b") == "https://example.org/museum#a b"
    assert only_empty.text("see https://example.org/museum#d_quiet.") == "see :d_quiet."


def test_validate_writes_results_and_short_fields_as_each_file_does(capsys):
    typo = AUTHORING / "mistakes" / "profile_disposition_typo.ttl"
    code, out, _ = _run(capsys, "validate", "--no-reasoner", "--json",
                        "--domain", MUSEUM / "museum.ttl", "--profile", typo)
    assert code == 1
    [v] = json.loads(out)["violations"]
    assert v["focus"] == "https://example.org/museum/users/theo#g-artwork"
    assert v["focus_short"] == ":g-artwork"  # the profile's own ``:``
    assert v["value_short"] == "museum:d_artwrk"
    assert "grade :g-artwork names museum:d_artwrk" in v["message"]
    assert "https://" not in v["message"]
    code, out, _ = _run(capsys, "validate", "--no-reasoner",
                        "--domain", MUSEUM / "museum.ttl", "--profile", typo)
    assert f"{typo}: :g-artwork — " in out


def test_warnings_and_negotiate_json_use_the_domain_files_prefixes(capsys, tmp_path):
    domain = tmp_path / "museum.ttl"
    shutil.copy(MUSEUM / "museum.ttl", domain)
    with domain.open("a", encoding="utf-8") as f:  # a condition that activates nothing: a warning
        f.write(':idle a owl:Class ; rdfs:subClassOf re:StatusCondition ; rdfs:label "idle"@en .\n')
    code, out, err = _run(capsys, "negotiate", "--json", "--first", "1", "--domain", domain,
                          "--context", MUSEUM / "context.ttl", "--user", *THEO, "--user", *CARLA)
    assert code == 0, err
    payload = json.loads(out)
    [warning] = [w for w in payload["warnings"] if "idle" in w]
    assert ": :idle — status condition :idle activates no known disposition" in warning
    assert [t["task_short"] for t in payload["contended_tasks"]] == [":useGalleryLift"]
    assert payload["transcript"][0]["disclosed_short"] == [":sensory_sensitive"]
    code, out, err = _run(capsys, "negotiate", "--first", "1", "--domain", domain,
                          "--context", MUSEUM / "context.ttl", "--user", *THEO, "--user", *CARLA)
    assert ":idle — status condition :idle" in err
    assert ":useGalleryLift (default contended task" in out
    assert "https://example.org/museum#" not in out + err


def test_explain_writes_the_context_and_the_active_profile_as_their_files_do(capsys):
    """The airport context and Alice's profile each bind ``:`` to their own namespace:
    explain writes their nodes with it, in JSON (``*_short``) and in text."""
    personas = ROOT / "examples" / "replication" / "personas" / "A"
    args = ["explain", "--context", ROOT / "examples/replication/airport/context.ttl",
            "--profile", personas / "ethic_profiles.ttl",
            "--status", personas / "user_status_airport.ttl"]
    code, out, _ = _run(capsys, *args, "--json")
    assert code == 0
    payload = json.loads(out)
    assert payload["context"]["iri"].endswith("/replication/airport#context")
    assert payload["context"]["iri_short"] == ":context"
    assert payload["active_profile"]["context_profile"].endswith("/personas/A#airport")
    assert payload["active_profile"]["context_profile_short"] == ":airport"
    code, out, _ = _run(capsys, *args)
    assert code == 0
    assert "Context :context\n" in out and "Active profile: :airport for air:Airport" in out
