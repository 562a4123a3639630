"""docs/authoring.md, run as written: a fresh virtualenv, ``pip install .``, every command.

The source tree is copied out of the checkout and installed with ``pip
install --no-deps`` into a new virtualenv, from a working folder outside the
checkout, so the page can only use what an installed robethichor ships: the
package is the wheel's, the dependencies are those of the environment the
test runs in. Outside a virtualenv the new one sees them through
``--system-site-packages``. Inside one (as the README recommends) that flag
would show only the base interpreter's packages, so the running environment's
site-packages folders are also listed in a ``.pth`` file of the new one; a
``.pth`` line adds a folder without running that folder's own ``.pth`` files,
so an editable install of this checkout there stays out of sight and
``import robethichor`` finds the wheel. Every ``sh`` block of the page then
runs, in order, in one bash script; the ``text`` block under a command lists
lines its output must contain, in that order. The page's fixed ports are
swapped for kernel-chosen free ones; the agents it starts are killed in
``finally`` with their process group.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import socket
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PAGE = ROOT / "docs" / "authoring.md"
PORTS = ("7501", "7502")  # the Zenoh endpoints; HTTP ports are the kernel's (port 0)
MARK = "@@robethichor-block-{}@@"

pytestmark = [pytest.mark.slow, pytest.mark.network]


def blocks(text: str) -> list[tuple[str, str]]:
    """The page's top-level fenced blocks as ``(language, body)``, in order."""
    return [(m.group(1), m.group(2))
            for m in re.finditer(r"(?ms)^```(\w*)\n(.*?)^```\s*$", text)]


def steps(text: str) -> list[tuple[str, list[str]]]:
    """Each ``sh`` block with the expected lines of the ``text`` block right after it."""
    found = blocks(text)
    out = []
    for k, (language, body) in enumerate(found):
        if language != "sh":
            continue
        expected: list[str] = []
        if k + 1 < len(found) and found[k + 1][0] == "text":
            expected = [line.strip() for line in found[k + 1][1].splitlines() if line.strip()]
        out.append((body, expected))
    return out


def _free_port() -> str:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return str(probe.getsockname()[1])


def test_the_page_has_the_walkthrough_the_issue_asks_for():
    text = PAGE.read_text(encoding="utf-8")
    commands = "\n".join(body for body, _ in steps(text))
    assert "robethichor init" in commands
    assert "owl:imports <https://w3id.org/robethichor/paper>" in text  # imports paper
    assert "late_for_exam.rq" in commands  # a domain rule
    assert "/observations" in commands and "--observations" in commands
    assert commands.count("robethichor agent") == 2 and "/negotiations" in commands
    assert all(expected for _, expected in steps(text)[:3])


@pytest.fixture(scope="module")
def venv(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("tutorial")
    source = root / "source"
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", ".*")
    for name in ("pyproject.toml", "README.md", "LICENSE"):
        if (ROOT / name).exists():
            shutil.copy2(ROOT / name, source / name if source.exists() else _mkdir(source) / name)
    for name in ("robethichor", "ontologies", "shapes", "rules", "examples"):
        shutil.copytree(ROOT / name, source / name, ignore=ignore)
    env_dir = root / "venv"
    # No pip of its own (``ensurepip`` costs seconds of CPU): the machine's pip, seen
    # through the system site-packages, installs into the virtualenv it runs in.
    subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", "--without-pip",
                    str(env_dir)], check=True, timeout=120)
    python = env_dir / "bin" / "python"
    _see_running_environment(python)
    clean = {key: value for key, value in os.environ.items() if key != "PYTHONPATH"}
    done = subprocess.run(
        [str(python), "-m", "pip", "install", "--no-deps", "--quiet", "--disable-pip-version-check",
         str(source)], cwd=root, env=clean, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    where = subprocess.run([str(python), "-c", "import robethichor; print(robethichor.__file__)"],
                           cwd=root, env=clean, capture_output=True, text=True, timeout=60,
                           check=True)
    assert Path(where.stdout.strip()).is_relative_to(env_dir), where.stdout
    return env_dir


def _see_running_environment(python: Path) -> None:
    """Inside a virtualenv, let the new one see this one's packages (pip included)."""
    if sys.prefix == sys.base_prefix:
        return  # --system-site-packages already shows the machine's packages
    where = "import sysconfig; print(sysconfig.get_path('purelib'))"
    purelib = subprocess.run([str(python), "-c", where], capture_output=True, text=True,
                             timeout=60, check=True).stdout.strip()
    folders = [entry for entry in sys.path
               if Path(entry).name in ("site-packages", "dist-packages") and Path(entry).is_dir()]
    Path(purelib, "_running_environment.pth").write_text("\n".join(folders) + "\n")


def _mkdir(path: Path) -> Path:
    path.mkdir(parents=True, exist_ok=True)
    return path


def test_every_command_of_the_page_runs_and_prints_what_it_says(venv, tmp_path):
    text = PAGE.read_text(encoding="utf-8")
    for port in PORTS:
        text = text.replace(port, _free_port())
    work = _mkdir(tmp_path / "work")
    script = ["set -e", "set -o pipefail"]
    page_steps = steps(text)
    for k, (body, _) in enumerate(page_steps):
        script += [f"printf '\\n{MARK.format(k)}\\n'", body]
    env = {**os.environ, "PATH": f"{venv / 'bin'}{os.pathsep}{os.environ.get('PATH', '')}",
           "VIRTUAL_ENV": str(venv), "COLUMNS": "200"}
    env.pop("PYTHONPATH", None)
    process = subprocess.Popen(["bash", "-c", "\n".join(script)], cwd=work, env=env,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               start_new_session=True)
    try:
        out, err = process.communicate(timeout=420)
    finally:
        try:
            os.killpg(process.pid, signal.SIGKILL)  # the agents, if a step failed
        except ProcessLookupError:
            pass
        process.wait(timeout=30)
    outputs = re.split(r"@@robethichor-block-\d+@@\n", out)[1:]
    logs = "".join(f"\n--- {log.name}\n{log.read_text(errors='replace')[-2000:]}"
                   for log in sorted(work.glob("*.log")))
    assert process.returncode == 0, (
        f"step {len(outputs)} failed:\n{page_steps[len(outputs) - 1][0]}\n--- stdout\n"
        f"{outputs[-1] if outputs else out}\n--- stderr\n{err[-4000:]}{logs}")
    assert len(outputs) == len(page_steps)
    missing = []
    for (body, expected), output in zip(page_steps, outputs, strict=True):
        position = 0
        for line in expected:
            found = output.find(line, position)
            if found < 0:
                missing.append(f"{body}\n--- expected {line!r} in:\n{output}")
                break
            position = found + len(line)
    assert missing == []
