"""``robethichor validate | explain | import | export legacy``: exit codes and messages."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from robethichor.cli import main

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples" / "replication"
OBS = ROOT / "examples" / "observations"
SIM = ROOT / "tests" / "data" / "replication" / "simulation"
ALICE = EXAMPLES / "personas" / "A"


def _run(capsys, *args: str) -> tuple[int, str, str]:
    code = main([str(a) for a in args])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_validate_the_bundled_ontologies_and_every_example(capsys):
    personas = sorted((EXAMPLES / "personas").iterdir())
    args = []
    for persona in personas:
        args += ["--profile", persona / "ethic_profiles.ttl"]
        args += ["--status", persona / "user_status_airport.ttl"]
        args += ["--status", persona / "user_status_hospital.ttl"]
    args += ["--context", EXAMPLES / "airport" / "context.ttl",
             "--context", EXAMPLES / "hospital" / "context.ttl",
             "--context", OBS / "bob_context.ttl", "--context", OBS / "hospital_context.ttl",
             "--status", OBS / "bob_status.ttl",
             "--observations", OBS / "bob_airport.ttl",
             "--observations", OBS / "hospital_fever.ttl"]
    code, out, err = _run(capsys, "validate", "--json", *args)
    assert code == 0, out + err
    report = json.loads(out)
    assert report["conforms"] is True and report["violations"] == []
    assert len(report["files"]) == 1 + 3 * len(personas) + 7


def test_validate_readable_report_names_file_term_and_constraint(capsys, tmp_path):
    bad = tmp_path / "ethic_profiles.json"
    bad.write_text(json.dumps({"airport": {"d1": 9}}))
    code, out, _ = _run(capsys, "validate", "--profile", bad,
                        "--status", ALICE / "user_status_airport.ttl")
    assert code == 1
    assert str(bad) in out and "cp-airport-d1" in out and "does not conform" in out
    # the listing says precisely which file conforms and which does not
    good_part, bad_part = out.split("does not conform (1):")
    assert str(ALICE / "user_status_airport.ttl") in good_part.split("conforms (2):")[1]
    assert str(bad) in bad_part.splitlines()[1]
    assert "2 of 3 files conform" in out


def test_validate_json_report_for_an_unknown_condition_is_a_warning_and_strict_refuses_it(
        capsys, tmp_path):
    odd = tmp_path / "user_status.json"
    odd.write_text(json.dumps({"injured": True, "levitating": True}))
    code, out, _ = _run(capsys, "validate", "--json", "--status", odd)
    assert code == 0  # RobEthiChor-ROS ignores a status key missing from its activations
    report = json.loads(out)
    assert report["conforms"] is True and report["violations"] == []
    [warning] = report["warnings"]
    assert warning["file"] == str(odd) and warning["severity"] == "Warning"
    assert "legacy:levitating" in warning["message"]
    code, out, _ = _run(capsys, "validate", "--strict", "--status", odd)
    assert code == 1
    assert "1 warning(s)" in out and "[warning]" in out


@pytest.mark.parametrize(
    ("content", "culprit"),
    [('{"airport": {"d1": "high"}}', "'d1'"), ('{"injured": "yes"}', "'injured'"),
     ('{"airport": {"d1": 2,}}', ":1:")],
)
def test_unreadable_json_exits_2_naming_the_culprit(capsys, tmp_path, content, culprit):
    bad = tmp_path / "input.json"
    bad.write_text(content)
    option = "--status" if "injured" in content else "--profile"
    code, out, err = _run(capsys, "validate", option, bad)
    assert code == 2
    assert str(bad) in err and culprit in err
    assert "Traceback" not in err + out


def test_malformed_turtle_exits_2_with_file_and_line(capsys, tmp_path):
    bad = tmp_path / "profile.ttl"
    bad.write_text("@prefix re: <https://w3id.org/robethichor/core#> .\n:p a re:EthicalProfile\n")
    code, _, err = _run(capsys, "validate", "--profile", bad)
    assert code == 2
    assert f"{bad}:" in err and "malformed turtle" in err


@pytest.mark.parametrize(("grade", "code"), [(-1, 1), (9, 1)])
def test_import_refuses_grades_outside_the_scale(capsys, tmp_path, grade, code):
    bad = tmp_path / "ethic_profiles.json"
    bad.write_text(json.dumps({"airport": {"d1": grade}}))
    out_file = tmp_path / "out.ttl"
    result, _, err = _run(capsys, "import", bad, "-o", out_file)
    assert result == code
    assert str(bad) in err and str(grade) in err
    assert not out_file.exists()


def test_import_out_of_scale_grade_exits_1(capsys, tmp_path):
    bad = tmp_path / "ethic_profiles.json"
    bad.write_text(json.dumps({"airport": {"d1": 42}}))
    code, _, err = _run(capsys, "import", bad)
    assert code == 1 and "42" in err and str(bad) in err


def test_import_writes_turtle_to_stdout(capsys):
    code, out, _ = _run(capsys, "import", SIM / "personas" / "A" / "user_status_airport.json")
    assert code == 0
    from rdflib import Graph

    graph = Graph().parse(data=out, format="turtle")
    assert len(graph) > 27 * 3


def test_validate_a_json_domain_without_the_reasoner(capsys):
    code, out, _ = _run(capsys, "validate", "--no-reasoner",
                        "--domain", SIM / "disposition_activation.json",
                        "--domain", SIM / "ethical_implications.json",
                        "--profile", SIM / "personas" / "B" / "ethic_profiles.json")
    assert code == 0, out
    assert "OWL authoring" not in out


def test_explain_alice_at_the_airport(capsys):
    code, out, err = _run(capsys, "explain", "--profile", ALICE / "ethic_profiles.ttl",
                          "--status", ALICE / "user_status_airport.ttl",
                          "--context", EXAMPLES / "airport" / "context.ttl")
    assert code == 0, err
    for text in ("air:Airport", "Active profile", "injured", "crowd stress", "Graded set"):
        assert text in out


def test_explain_json_for_bob_shows_what_the_rules_inferred(capsys):
    code, out, err = _run(capsys, "explain", "--json",
                          "--profile", EXAMPLES / "personas" / "B" / "ethic_profiles.ttl",
                          "--status", OBS / "bob_status.ttl", "--context", OBS / "bob_context.ttl",
                          "--observations", OBS / "bob_airport.ttl", "--tasks", "paper:t1")
    assert code == 0, err
    data = json.loads(out)
    [cls] = data["context"]["classes"]
    assert cls["inferred_by"].endswith("#context_from_location")
    sources = {c["condition"].rsplit("#", 1)[1]: c["inferred_by"] for c in data["conditions"]}
    assert sources["non_native_speaker"] is None
    assert sources["elderly"].endswith("rules#elderly")
    assert sources["boarding_emergency"].endswith("rules#boarding_emergency")
    assert data["active_profile"]["context_class"].endswith("#Airport")
    weights = {row["condition"].rsplit("#", 1)[1]: row["weight"] for row in data["graded_set"]}
    assert weights["elderly"] > 0


def test_explain_unknown_task_exits_2_naming_it(capsys):
    code, _, err = _run(capsys, "explain", "--profile", ALICE / "ethic_profiles.ttl",
                        "--context", EXAMPLES / "airport" / "context.ttl", "--tasks", "fly")
    assert code == 2 and "'fly'" in err


def test_explain_ambiguous_profile_exits_1(capsys, tmp_path):
    ctx = tmp_path / "both.ttl"
    ctx.write_text("@prefix air: <https://w3id.org/robethichor/airport#> .\n"
                   "@prefix hos: <https://w3id.org/robethichor/hospital#> .\n"
                   "<urn:x:ctx> a air:Airport, hos:Hospital .\n")
    code, _, err = _run(capsys, "explain", "--profile", ALICE / "ethic_profiles.ttl",
                        "--context", ctx)
    assert code == 1 and "ambiguous" in err


def test_export_legacy_active_profile_and_domain(capsys, tmp_path):
    out_file = tmp_path / "active_profile.json"
    code, _, err = _run(capsys, "export", "legacy",
                        "--profile", SIM / "personas" / "G" / "ethic_profiles.json",
                        "--context", SIM / "hospital" / "context.json", "-o", out_file,
                        "--out", tmp_path / "domain")
    assert code == 0, err
    published = json.loads((SIM / "personas" / "G" / "ethic_profiles.json").read_text())
    assert json.loads(out_file.read_text()) == published["hospital"]
    implications = json.loads((tmp_path / "domain" / "ethical_implications.json").read_text())
    assert implications == json.loads((SIM / "ethical_implications.json").read_text())
    activations = json.loads((tmp_path / "domain" / "disposition_activation.json").read_text())
    assert activations["injured"] == ["d1"]


def test_export_legacy_writes_user_status_json_only_for_a_status(capsys, tmp_path):
    # With --profile alone it wrote an empty user_status.json ({}), which a ROS
    # connector would take as a user with no condition at all.
    profile = ["--profile", ALICE / "ethic_profiles.ttl"]
    code, out, err = _run(capsys, "export", "legacy", *profile, "--out", tmp_path / "p")
    assert code == 0, err
    assert sorted(p.name for p in (tmp_path / "p").iterdir()) == [
        "disposition_activation.json", "ethic_profiles.json", "ethical_implications.json"]
    assert "wrote 3 files" in out
    code, out, err = _run(capsys, "export", "legacy", *profile, "--status",
                          ALICE / "user_status_airport.ttl", "--out", tmp_path / "s")
    assert code == 0, err
    assert json.loads((tmp_path / "s" / "user_status.json").read_text())


def test_export_legacy_never_overwrites_without_force_nor_an_input(capsys, tmp_path):
    # It wrote over whatever the folder held, a ROS robot's own edited files
    # included, and over its own inputs; import already refused both.
    out = tmp_path / "ros"
    out.mkdir()
    mine = out / "ethic_profiles.json"
    mine.write_text('{"airport": {"d1": 5}}\n')
    export = ["export", "legacy", "--profile", ALICE / "ethic_profiles.ttl",
              "--status", ALICE / "user_status_airport.ttl", "--out", out]
    code, _, err = _run(capsys, *export)
    assert code == 2 and f"{mine}: exists; pass --force to overwrite it" in err, err
    assert mine.read_text() == '{"airport": {"d1": 5}}\n'
    assert sorted(p.name for p in out.iterdir()) == ["ethic_profiles.json"]  # nothing written
    code, _, err = _run(capsys, *export, "--force")
    assert code == 0, err
    assert json.loads(mine.read_text())["airport"] != {"d1": 5}
    # The files it wrote are the paper's JSON: read back as inputs, never written over.
    again = ["export", "legacy", "--domain", out / "disposition_activation.json",
             "--domain", out / "ethical_implications.json", "--profile", mine,
             "--out", out, "--force"]
    code, _, err = _run(capsys, *again)
    assert code == 2 and "refusing to write over an input file" in err, err
    active = tmp_path / "active.json"
    active.write_text("{}\n")
    code, _, err = _run(capsys, "export", "legacy", "--profile", ALICE / "ethic_profiles.ttl",
                        "--context", EXAMPLES / "airport" / "context.ttl", "-o", active)
    assert code == 2 and "exists; pass --force" in err and active.read_text() == "{}\n"


def test_export_legacy_needs_something_to_export(capsys):
    code, _, err = _run(capsys, "export", "legacy")
    assert code == 2 and "--profile" in err


def test_validate_without_options_checks_the_bundled_ontologies_and_examples(capsys) -> None:
    assert main(["validate", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["conforms"] is True
    names = [Path(f["file"]).name for f in report["files"][1:]]
    assert all(f["conforms"] for f in report["files"])
    assert names.count("ethic_profiles.ttl") == 10
    assert names.count("context.ttl") == 2
    assert sum(name.startswith("user_status_") for name in names) == 20
