"""``--zenoh-config`` with a key Zenoh does not know: a clear error, never a ZError traceback."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from robethichor._errors import InputError
from robethichor.transport import zenoh_config


def test_an_unknown_zenoh_key_is_an_input_error_naming_it() -> None:
    with pytest.raises(InputError) as caught:
        zenoh_config(zenoh_options={"transport/link/no_such_knob": 3})
    assert caught.value.term == "transport/link/no_such_knob"
    assert "no_such_knob" in str(caught.value)
    assert ".rs:" not in str(caught.value)  # no Rust source location for the user


def test_a_known_zenoh_key_is_applied() -> None:
    config = zenoh_config(zenoh_options={"transport/link/tx/lease": 2500})
    assert "2500" in config.get_json("transport/link/tx/lease")


@pytest.mark.network
def test_the_agent_exits_2_without_a_traceback(tmp_path: Path) -> None:
    options = tmp_path / "zenoh.json"
    options.write_text('{"no/such/key": true}', encoding="utf-8")
    done = subprocess.run(
        [sys.executable, "-m", "robethichor", "agent", "--name", "a", "--insecure",
         "--http", "127.0.0.1:0", "--zenoh-config", str(options)],
        capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL,
    )
    assert done.returncode == 2, done.stderr
    assert "no/such/key" in done.stderr
    assert "Traceback" not in done.stderr
