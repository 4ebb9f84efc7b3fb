"""The secure quick start from a non-editable install (issue 14).

THE SLOWEST TEST OF THE SUITE (about half a minute): it builds a wheel of
this checkout once (``pip wheel --no-deps``, into a temporary folder), installs
it into a fresh virtual environment whose dependencies come from the test's
own environment (a path to its site-packages, so nothing is downloaded and
the editable install is not seen), and from an empty working directory
outside the checkout runs README's and docs/security.md's quick start as a
user would:

    opportune certs deploy/credentials
    opportune up office-secure
    opportune submit GoTo ... --deployment office-secure --credentials deploy/credentials

(``up`` on a free port and robot of its own, never the default 7461).  Before
the fix the built-in deployment looked for its credentials inside the
installed package and stopped with ``missing_credentials``.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
from pathlib import Path

import pytest

from tests.conftest import until

pytestmark = pytest.mark.slow  # every test here starts processes


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture
def installed(installed_venv: Path) -> Path:
    """The shared venv's bin folder (tests/integration/conftest.py)."""
    return installed_venv / "bin"


def test_the_secure_quick_start_runs_from_an_installed_package(installed, tmp_path):
    work = tmp_path / "somewhere"
    work.mkdir()
    opportune = str(installed / "opportune")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["PATH"] = f"{installed}{os.pathsep}{env.get('PATH', '')}"

    def run(*args: str, timeout: float = 120) -> subprocess.CompletedProcess[str]:
        return subprocess.run([opportune, *args], cwd=work, env=env, capture_output=True, text=True, timeout=timeout)

    certs = run("certs", "deploy/credentials")
    assert certs.returncode == 0, certs.stderr
    assert (work / "deploy" / "credentials" / "ca.pem").is_file()

    port, robot = _free_port(), f"installed-{os.getpid()}"
    log = (tmp_path / "up.log").open("w")
    up = subprocess.Popen([opportune, "up", "office-secure", "--port", str(port), "--robot", robot],
                          cwd=work, env=env, stdout=log, stderr=subprocess.STDOUT)  # fmt: skip
    try:
        tries: list[subprocess.CompletedProcess[str]] = []

        def submit() -> bool:  # until the deployment is up and takes it (or it stopped: judged below)
            tries.append(run("submit", "GoTo", "--owner", "Grace", "--param", "room=Lab", "--window", "0:90000",
                             "--deployment", "office-secure", "--credentials", "deploy/credentials",
                             "--connect", f"tls/127.0.0.1:{port}", "--robot", robot, "--timeout", "5"))  # fmt: skip
            return tries[-1].returncode == 0 or up.poll() is not None

        until("a submission taken", submit, 90, every_s=1, give_up=True)
        submitted = tries[-1] if tries else None
        output = (tmp_path / "up.log").read_text()
        assert up.poll() is None, f"opportune up office-secure stopped:\n{output}"
        assert "missing_credentials" not in output, output
        assert submitted is not None, output
        assert submitted.returncode == 0, f"{submitted.stdout}{submitted.stderr}\n{output}"
        assert "accepted" in submitted.stdout, submitted.stdout
    finally:
        up.send_signal(signal.SIGTERM)
        try:
            up.wait(timeout=60)
        except subprocess.TimeoutExpired:
            up.kill()
            up.wait()
        log.close()
        print((tmp_path / "up.log").read_text())
    assert up.returncode == 0


def test_a_missing_folder_is_named_where_it_was_looked_for(installed, tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    r = subprocess.run([str(installed / "opportune"), "up", "office-secure", "--port", str(_free_port()),
                        "--robot", f"nocreds-{os.getpid()}"],
                       cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)  # fmt: skip
    out = r.stdout + r.stderr
    assert r.returncode != 0
    assert "missing_credentials" in out and str(tmp_path / "deploy" / "credentials") in out, out
