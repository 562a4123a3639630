"""Robot identities: ``robethichor identity new``, the trust folder, and how an agent starts.

An agent starts only with an identity and a trust folder, or with an explicit
``--insecure`` (which it warns about and shows in ``/health``); a bad key file,
a malformed trust folder or another robot's key end with exit 2 and a message
naming the file.
"""

from __future__ import annotations

import stat
import subprocess
import sys
from pathlib import Path

import httpx
import pytest
from agent_support import READY_S

from robethichor._errors import InputError
from robethichor.agent import AgentConfig, AgentProcess
from robethichor.agent._process import startup_warnings
from robethichor.transport import Identity, TrustStore, new_identity

pytestmark = [pytest.mark.network, pytest.mark.slow]  # CLI processes, one agent: seconds


def _cli(*args: str, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "robethichor", *args], capture_output=True,
                          text=True, timeout=timeout, check=False)


def test_identity_new_writes_a_private_key_and_a_public_line(tmp_path: Path) -> None:
    done = _cli("identity", "new", "--name", "robot-a", "--out", str(tmp_path / "keys"))
    assert done.returncode == 0, done.stderr
    key, public = tmp_path / "keys" / "robot-a.key", tmp_path / "keys" / "robot-a.pub"
    assert stat.S_IMODE(key.stat().st_mode) == 0o600
    line = public.read_text().strip().split()
    assert line[:2] == ["robethichor-ed25519", "robot-a"]
    # The public line is the private key's, bound to the name.
    identity = Identity.load(key, name="robot-a")
    trust = TrustStore.load(tmp_path / "keys")
    assert trust.verify("robot-a", identity.sign(b"hello"), b"hello")
    assert not trust.verify("robot-b", identity.sign(b"hello"), b"hello")
    again = _cli("identity", "new", "--name", "robot-a", "--out", str(tmp_path / "keys"))
    assert again.returncode == 2 and "already exists" in again.stderr
    bad = _cli("identity", "new", "--name", "robot/a", "--out", str(tmp_path))
    assert bad.returncode == 2 and "--name" in bad.stderr and "Traceback" not in bad.stderr


def test_the_trust_folder_accepts_two_keys_per_robot_and_rejects_bad_files(
    tmp_path: Path,
) -> None:
    old_key, _ = new_identity("robot-a", tmp_path / "old")
    new_key, new_pub = new_identity("robot-a", tmp_path / "new")
    trust = tmp_path / "trust"
    trust.mkdir()
    (trust / "robot-a.pub").write_bytes((tmp_path / "old" / "robot-a.pub").read_bytes())
    (trust / "robot-a.2.pub").write_bytes(new_pub.read_bytes())  # a rotation under way
    store = TrustStore.load(trust)
    for key in (old_key, new_key):
        assert store.verify("robot-a", Identity.load(key, name="robot-a").sign(b"m"), b"m")
    # The same key under another name is refused, naming the file.
    (trust / "robot-z.pub").write_text(
        (trust / "robot-a.2.pub").read_text().replace("robot-a", "robot-z"))
    with pytest.raises(InputError, match="robot-z.pub.*already bound to 'robot-a'"):
        TrustStore.load(trust)
    (trust / "robot-z.pub").write_text("ssh-ed25519 AAAA robot-z\n")
    with pytest.raises(InputError, match="robot-z.pub"):
        TrustStore.load(trust)
    with pytest.raises(InputError, match="not an unencrypted PEM private key"):
        Identity.load(trust / "robot-a.pub", name="robot-a")


def test_an_agent_needs_an_identity_or_an_explicit_insecure(tmp_path: Path) -> None:
    common = ("agent", "--name", "robot-a", "--http", "127.0.0.1:0")
    neither = _cli(*common)
    assert neither.returncode == 2 and "--insecure" in neither.stderr
    mine, _ = new_identity("robot-a", tmp_path / "a")
    other, other_pub = new_identity("robot-b", tmp_path / "b")
    trust = tmp_path / "trust"
    trust.mkdir()
    (trust / "robot-a.pub").write_text(
        other_pub.read_text().replace("robot-b", "robot-a"))  # robot-b's key, named robot-a
    wrong = _cli(*common, "--identity", str(mine), "--trust", str(trust))
    assert wrong.returncode == 2 and "another key" in wrong.stderr
    (trust / "robot-a.pub").write_text("not a key\n")
    broken = _cli(*common, "--identity", str(mine), "--trust", str(trust))
    assert broken.returncode == 2 and "robot-a.pub" in broken.stderr
    both = _cli(*common, "--identity", str(mine), "--trust", str(trust), "--insecure")
    assert both.returncode == 2 and "--insecure cannot be combined" in both.stderr
    for done in (neither, wrong, broken, both):
        assert "Traceback" not in done.stderr


@pytest.mark.network
def test_insecure_is_announced_and_shown_in_health() -> None:
    agent = AgentProcess("robot-open", args=["--log-level", "warning"], insecure=True,
                         ready_timeout=READY_S)
    try:
        health = agent.expect(agent.http().get("/health"))
        assert health["authenticated"] is False
        with httpx.Client(base_url=agent.url, timeout=10) as bare:
            assert bare.get("/health").json() == {"status": "ok"}
        log = agent.log_text()
    finally:
        agent.stop()
    assert "--insecure: sessions are not authenticated" in log


def test_exposed_secrets_and_an_open_insecure_connector_are_warned_about(
    tmp_path: Path,
) -> None:
    token = tmp_path / "token"
    token.write_text("x" * 32)
    token.chmod(0o644)
    key, _ = new_identity("robot-a", tmp_path / "keys")
    key.chmod(0o640)
    secure = AgentConfig(name="robot-a", identity=key, trust=tmp_path / "keys")
    found = startup_warnings(secure, token)
    assert any("token file" in w and "readable by other users" in w for w in found)
    assert any("identity" in w and "readable by other users" in w for w in found)
    token.chmod(0o600)
    key.chmod(0o600)
    assert startup_warnings(secure, token) == []
    exposed = AgentConfig(name="robot-a", insecure=True, http_host="0.0.0.0")
    found = startup_warnings(exposed, token)
    assert any("not authenticated" in w for w in found)
    assert any("0.0.0.0, not loopback" in w for w in found)
