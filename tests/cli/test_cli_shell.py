"""The command-line shell: usage errors and user errors end with a message and an exit code."""

from __future__ import annotations

import os
import signal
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


def _script(code: str, *argv: str, stdout: int | None = None,
            ) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-c", code, *argv], stdout=stdout,
                            stderr=subprocess.PIPE, text=True)


_RUN = "import sys\nfrom robethichor.cli import run\nsys.argv = ['robethichor', *sys.argv[1:]]\n"


@pytest.mark.network  # starts a Python process
@pytest.mark.parametrize("argv", [["paths"], ["validate"], ["--version"]])
def test_a_reader_that_went_away_is_exit_141_not_a_verdict(argv: list[str]) -> None:
    # `robethichor validate | head -1` exited 1, the code of "does not conform",
    # from rich's and click's handling of the closed pipe, with nothing said.
    read, write = os.pipe()
    os.close(read)  # no reader at all: the command's first write fails
    try:
        child = _script(_RUN + "run()", *argv, stdout=write)
    finally:
        os.close(write)
    try:
        _, err = child.communicate(timeout=120)
    finally:
        child.kill()
    assert child.returncode == 141, err
    assert "Traceback" not in err and "Exception ignored" not in err, err


@pytest.mark.network  # starts a Python process
def test_ctrl_c_mid_command_is_exit_130_with_a_word() -> None:
    # The command blocks where the domain loads (the event the test waits for),
    # and Ctrl-C arrives there.
    blocked = _RUN + (
        "import time\nimport robethichor.ontology as o\n"
        "def held(*a, **k):\n    print('loading', file=sys.stderr, flush=True)\n"
        "    time.sleep(120)\n"
        "o.load_domain = held\nrun()")
    child = _script(blocked, "validate", "--no-reasoner", "--domain", __file__,
                    stdout=subprocess.PIPE)
    try:
        assert child.stderr is not None
        assert child.stderr.readline() == "loading\n"
        child.send_signal(signal.SIGINT)
        out, err = child.communicate(timeout=60)
    finally:
        child.kill()
    assert child.returncode == 130, err
    assert err.strip() == "aborted" and out == ""
