"""``--zenoh-config`` with a key Zenoh does not know: a clear error, never a ZError traceback."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from robethichor._errors import InputError
from robethichor.transport import zenoh_config, zenoh_options_file


def test_an_unknown_zenoh_key_is_an_input_error_naming_it() -> None:
    with pytest.raises(InputError) as caught:
        zenoh_config(zenoh_options={"transport/link/no_such_knob": 3})
    assert caught.value.term == "transport/link/no_such_knob"
    assert "no_such_knob" in str(caught.value)
    assert ".rs:" not in str(caught.value)  # no Rust source location for the user


def test_a_known_zenoh_key_is_applied() -> None:
    config = zenoh_config(zenoh_options={"transport/link/tx/lease": 2500})
    assert "2500" in config.get_json("transport/link/tx/lease")


@pytest.mark.parametrize("content, message", [
    (b'["transport/link/tx/lease"]', "JSON object"),
    (b'{"transport/link/tx/lease": ', "not JSON"),
    (b'\xff\xfe{}', "not UTF-8"),
    (b"", "empty"),
])
def test_the_options_file_is_refused_naming_it(tmp_path: Path, content: bytes,
                                               message: str) -> None:
    options = tmp_path / "zenoh.json"
    options.write_bytes(content)
    with pytest.raises(InputError) as caught:
        zenoh_options_file(options)
    assert message in str(caught.value) and str(caught.value.source) == str(options)


def test_a_fifo_as_the_options_file_is_refused_at_once(tmp_path: Path) -> None:
    fifo = tmp_path / "zenoh.json"
    os.mkfifo(fifo)  # no writer: an open() would block forever
    with pytest.raises(InputError) as caught:
        zenoh_options_file(fifo)
    assert "FIFO" in str(caught.value)


def test_the_options_file_gives_its_object(tmp_path: Path) -> None:
    options = tmp_path / "zenoh.json"
    options.write_text('{"transport/link/tx/lease": 2500}')
    assert zenoh_options_file(options) == {"transport/link/tx/lease": 2500}
    assert zenoh_options_file(None) is None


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
