"""``robethichor import`` never loses a file: no silent overwrite, no clash, never an input."""

from __future__ import annotations

import json
from pathlib import Path

from robethichor.cli import main

ROOT = Path(__file__).resolve().parents[2]
SIM = ROOT / "tests" / "data" / "replication" / "simulation" / "personas"


def _run(capsys, *args) -> tuple[int, str]:
    code = main([str(a) for a in args])
    out = capsys.readouterr()
    return code, out.out + out.err


def test_an_existing_output_is_kept_without_force(capsys, tmp_path):
    target = tmp_path / "alice.ttl"
    target.write_text("# mine\n")
    code, text = _run(capsys, "import", SIM / "A" / "ethic_profiles.json", "-o", target)
    assert code == 2 and "--force" in text and "Traceback" not in text
    assert target.read_text() == "# mine\n"
    code, _ = _run(capsys, "import", SIM / "A" / "ethic_profiles.json", "-o", target, "--force")
    assert code == 0 and "re:EthicalProfile" in target.read_text()


def test_same_stems_get_distinct_outputs_and_nothing_is_lost(capsys, tmp_path):
    out = tmp_path / "out"
    code, text = _run(capsys, "import", SIM / "A" / "ethic_profiles.json",
                      SIM / "B" / "ethic_profiles.json", "--out", out)
    assert code == 0, text
    assert sorted(p.name for p in out.iterdir()) == ["A-ethic_profiles.ttl",
                                                      "B-ethic_profiles.ttl"]
    # a second run keeps both unless --force
    code, text = _run(capsys, "import", SIM / "A" / "ethic_profiles.json",
                      SIM / "B" / "ethic_profiles.json", "--out", out)
    assert code == 2 and "exists" in text


def test_inputs_that_still_clash_are_an_error(capsys, tmp_path):
    for folder in ("x/A", "y/A"):
        (tmp_path / folder).mkdir(parents=True)
        (tmp_path / folder / "user_status.json").write_text(json.dumps({"injured": True}))
    code, text = _run(capsys, "import", tmp_path / "x/A/user_status.json",
                      tmp_path / "y/A/user_status.json", "--out", tmp_path / "out")
    assert code == 2 and "same file" in text
    assert not (tmp_path / "out").exists()


def test_writing_over_an_input_is_always_refused(capsys, tmp_path):
    source = tmp_path / "x.json"
    source.write_text(json.dumps({"injured": True}))
    for extra in ((), ("--force",)):
        code, text = _run(capsys, "import", source, "-o", source, *extra)
        assert code == 2 and "over an input" in text
        assert json.loads(source.read_text()) == {"injured": True}


def test_out_naming_an_existing_file_is_a_clear_error(capsys, tmp_path):
    existing = tmp_path / "file.ttl"
    existing.write_text("# keep\n")
    code, text = _run(capsys, "import", SIM / "A" / "ethic_profiles.json", "--out", existing)
    assert code == 2 and "folder" in text and "Traceback" not in text
    assert existing.read_text() == "# keep\n"
