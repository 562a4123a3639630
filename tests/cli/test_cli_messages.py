"""The messages a new domain's author met in their first hour, each as it reads now.

Through the real command line (``robethichor.cli.main``) on real files: the
bundled personas and contexts given as the wrong kind of file, contexts with
no class or with two nodes, the same file named twice. Each test names the
message it guards.
"""

from __future__ import annotations

import json
from pathlib import Path

from robethichor.cli import main

ROOT = Path(__file__).resolve().parents[2]
REPLICATION = ROOT / "examples" / "replication"
PROFILE = REPLICATION / "personas" / "A" / "ethic_profiles.ttl"
STATUS = REPLICATION / "personas" / "A" / "user_status_airport.ttl"
CONTEXT = REPLICATION / "airport" / "context.ttl"


def _run(capsys, *args) -> tuple[int, str, str]:
    code = main([str(a) for a in args])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_a_context_with_two_nodes_says_so_once(capsys, tmp_path):
    two = tmp_path / "two.ttl"
    two.write_text("@prefix air: <https://w3id.org/robethichor/airport#> .\n"
                   "<urn:x:c1> a air:Airport .\n<urn:x:c2> a air:Airport .\n")
    code, out, _ = _run(capsys, "validate", "--no-reasoner", "--context", two)
    assert code == 1
    [line] = [x for x in out.splitlines() if "DocumentKind" in x]
    assert line.endswith("given as context, but found 2 contexts (nodes typed with a context "
                         "class or located somewhere), expected one: urn:x:c1, urn:x:c2")
    assert line.count("expected one") == 1


def test_a_file_of_another_kind_says_what_it_holds(capsys):
    code, out, _ = _run(capsys, "validate", "--no-reasoner", "--context", PROFILE,
                        "--profile", STATUS, "--status", CONTEXT)
    assert code == 1
    assert ("given as context, but no context (a node typed with a context class or located "
            "somewhere) found: this file holds an ethical profile (re:EthicalProfile), not a "
            "context") in out
    assert "this file holds a user status (re:UserStatus), not a profile" in out
    assert "given as status, but no re:UserStatus found: this file holds a context" in out
    code, _, err = _run(capsys, "explain", "--profile", STATUS, "--context", CONTEXT)
    assert code == 1
    assert "this file holds a user status (re:UserStatus), not a profile" in err


def test_a_context_with_no_known_class_lists_the_loaded_context_classes(capsys, tmp_path):
    somewhere = tmp_path / "somewhere.ttl"
    somewhere.write_text("@prefix re: <https://w3id.org/robethichor/core#> .\n"
                         "<urn:x:c1> re:locatedAt <urn:x:gate> .\n")
    code, out, _ = _run(capsys, "validate", "--no-reasoner", "--context", somewhere)
    assert code == 1
    [line] = [x for x in out.splitlines() if "no known context class" in x]
    assert "(its types: none)" in line and "(its types: )" not in line
    assert ("give it an rdf:type that is a context class of the loaded ontologies "
            "(air:Airport, ") in line
    assert "hos:Hospital" in line
    assert "urn:x:c1" in line  # an IRI prints as written (no emoji for ":x:")


def test_a_profile_given_as_domain_says_it_is_a_profile(capsys):
    code, out, err = _run(capsys, "validate", "--no-reasoner", "--domain", PROFILE)
    assert code == 2 and out == ""
    assert str(PROFILE) in err
    assert ("given as a domain ontology (--domain), but this file is an ethical profile "
            "(re:EthicalProfile)") in err
    assert "give it with --profile FILE" in err
    assert "HasValueConstraintComponent" not in err  # not read as a broken domain
    code, _, err = _run(capsys, "negotiate", "--domain", STATUS, "--context", CONTEXT,
                        "--user", PROFILE, STATUS, "--user", PROFILE, STATUS)
    assert code == 2 and "this file is a user status (re:UserStatus)" in err


def test_the_same_file_given_twice_is_checked_and_listed_once(capsys):
    paper = ROOT / "ontologies" / "paper.ttl"
    domain = ["--domain", paper, "--domain", paper, "--domain", ROOT / "ontologies/airport.ttl",
              "--domain", ROOT / "ontologies/hospital.ttl"]
    again = PROFILE.parent / ".." / "A" / PROFILE.name  # the same file, spelt otherwise
    twice = ["--profile", PROFILE, "--profile", again]
    code, out, _ = _run(capsys, "validate", "--no-reasoner", *domain, *twice)
    assert code == 0
    assert out.count(f"  {PROFILE}\n") == 1 and str(again) not in out
    assert f"{PROFILE} was given 2 times as --profile: checked once" in out
    assert f"{paper} was given 2 times as --domain: checked once" in out
    assert "conforms: 2 of 2 files conform" in out
    code, out, _ = _run(capsys, "validate", "--no-reasoner", "--json", *twice)
    payload = json.loads(out)
    assert [f["file"] for f in payload["files"]] == ["bundled ontologies", str(PROFILE)]
    assert payload["notes"] == [f"{PROFILE} was given 2 times as --profile: checked once"]


def test_a_file_in_another_format_than_its_name_says_which(capsys, tmp_path):
    # JSON saved as .ttl and Turtle saved as .jsonld or .json were "malformed
    # turtle: expected directive or statement" and "malformed JSON: Expecting
    # value", which never said what was wrong.
    turtle = PROFILE.read_text(encoding="utf-8")  # opens with comment lines
    assert turtle.startswith("#")
    json_as_ttl = tmp_path / "profile.ttl"
    json_as_ttl.write_text(json.dumps({"airport": {"d1": 5}}), encoding="utf-8")
    cases = [(json_as_ttl, "the file holds JSON (JSON-LD is read from a .jsonld file")]
    for name in ("profile.jsonld", "ethic_profiles.json"):
        (tmp_path / name).write_text(turtle, encoding="utf-8")
        cases.append((tmp_path / name, "the file holds Turtle (read from a .ttl file)"))
    for path, hint in cases:
        code, _, err = _run(capsys, "validate", "--profile", path)
        assert code == 2 and err.startswith(f"error: {path}:1: malformed ") and hint in err, err
    # A real syntax error in a file of the right format gets no such hint.
    broken = tmp_path / "broken.ttl"
    broken.write_text(turtle + "\n:oops re:gradeValue\n")
    code, _, err = _run(capsys, "validate", "--profile", broken)
    assert code == 2 and "malformed turtle" in err and "the file holds" not in err, err


def test_observations_of_two_users_are_refused_naming_both(capsys, tmp_path):
    # Every user node of an observations file is taken as the situation's user:
    # Dana got both ages, and with a shared file Eli did too.
    from robethichor._resources import data_dir

    campus = data_dir("examples") / "campus"
    two = tmp_path / "two.ttl"
    two.write_text("@prefix : <https://example.org/campus/situation#> .\n"
                   "@prefix re: <https://w3id.org/robethichor/core#> .\n"
                   ":dana a re:User ; re:age 30 .\n:eli a re:User ; re:age 80 .\n")
    said = f"{two}: found 2 users (:dana, :eli), expected at most one"
    domain = ["--domain", campus / "campus.ttl"]
    code, out, _ = _run(capsys, "validate", "--no-reasoner", *domain, "--observations", two)
    assert code == 1 and "given as observations, but found 2 users (:dana, :eli)" in out, out
    users = ["--user", campus / "users" / "dana_profile.ttl", campus / "users" / "dana_status.ttl",
             "--user", campus / "users" / "eli_profile.ttl", campus / "users" / "eli_status.ttl"]
    code, out, err = _run(capsys, "negotiate", *domain, "--context", campus / "context.ttl",
                          *users, "--observations", two)
    assert code == 1 and said in err and "wins" not in out, err
    code, _, err = _run(capsys, "explain", *domain, "--context", campus / "context.ttl",
                        "--profile", campus / "users" / "dana_profile.ttl", "--observations", two)
    assert code == 1 and said in err, err
    # One user (and the context) per file, as the campus example writes it, conforms.
    code, out, _ = _run(capsys, "validate", "--no-reasoner", *domain, "--observations",
                        campus / "observations.ttl")
    assert code == 0, out


def test_a_user_property_s_value_must_fit_its_range(capsys, tmp_path):
    # re:age "sixty" (or a domain's minutesLeft "five") conformed, and the rule
    # comparing it was silently false: the condition was never inferred.
    def observed(value: str) -> Path:
        path = tmp_path / f"obs{len(list(tmp_path.iterdir()))}.ttl"
        path.write_text("@prefix : <https://example.org/x#> .\n"
                        "@prefix re: <https://w3id.org/robethichor/core#> .\n"
                        f":u a re:User ; re:age {value} .\n")
        return path

    for value in ('"sixty"', '"70"@en', "70.5", "-3"):
        path = observed(value)
        code, out, _ = _run(capsys, "validate", "--observations", path)
        shown = value.split("@")[0].strip('"')
        assert code == 1 and f':u has re:age "{shown}": expected a value of datatype ' \
            "xsd:nonNegativeInteger, the declared rdfs:range of re:age" in out, out
        code, _, err = _run(capsys, "explain", "--profile", PROFILE, "--status", STATUS,
                            "--context", CONTEXT, "--observations", path)
        assert code == 1 and "re:age" in err, err
    for value in ("67", "0", '"67"^^<http://www.w3.org/2001/XMLSchema#nonNegativeInteger>'):
        code, out, _ = _run(capsys, "validate", "--observations", observed(value))
        assert code == 0, out
