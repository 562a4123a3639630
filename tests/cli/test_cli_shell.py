"""The command-line shell: usage errors and user errors end with a message and an exit code."""

from __future__ import annotations

import subprocess
import sys

import pytest

from robethichor.cli import main


@pytest.mark.parametrize(
    "argv",
    [
        ["validate", "--no-such-option"],
        ["negotiate"],
        ["experiment", "scalability"],
    ],
)
def test_usage_errors_exit_2_without_traceback(argv: list[str], capsys) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert "Usage:" in err or "Error" in err


def test_missing_file_is_exit_2_naming_the_file(tmp_path, capsys) -> None:
    missing = tmp_path / "nowhere.ttl"
    assert main(["validate", "--profile", str(missing)]) == 2
    assert str(missing) in capsys.readouterr().err


@pytest.mark.network  # starts a Python process
def test_console_script_exits_with_the_code() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "robethichor", "validate", "--no-such-option"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 2
    assert "Traceback" not in done.stderr
