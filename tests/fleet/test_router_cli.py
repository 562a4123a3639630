"""``robethichor router``'s own checks (the ACL it enforces: tests/fleet/test_fleet_acl.py)."""

from __future__ import annotations

import socket

import pytest


@pytest.mark.network
def test_a_router_on_a_busy_port_is_a_runtime_failure(capsys) -> None:
    from robethichor.cli import main

    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        assert main(["router", "--listen", f"tcp/127.0.0.1:{port}"]) == 3
    assert "cannot start the router" in capsys.readouterr().err
